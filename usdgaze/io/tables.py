"""Writing small CSV tables atomically (temporary file beside the target, then a rename)."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Iterable, Sequence

from usdgaze.errors import WriteError
from usdgaze.io.atomic import atomic_path


def write_csv(path: str | os.PathLike, header: Sequence[str], rows: Iterable[Sequence]) -> None:
    path = Path(path)
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "w", newline="", encoding="utf-8") as handle:
                writer = csv.writer(handle, lineterminator="\n")
                writer.writerow(header)
                writer.writerows(rows)
        except OSError as exc:
            raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
