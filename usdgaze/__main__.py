from usdgaze.cli import main

raise SystemExit(main())
