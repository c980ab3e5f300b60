"""What must hold before USD may parse a file, for every layer of a stack.

USD's text parser recurses per nesting level and a hostile file thousands of levels deep
kills the process (a signal, not an exception); a huge text layer makes it run out of
memory. So each layer is checked here first: a regular readable file, within
:data:`MAX_LAYER_BYTES`, and (text layers) nested at most :data:`MAX_NESTING` levels deep.
The nesting scan is one pass over a memory map: it skips strings, comments, paths and asset
paths the way USD's lexer reads them (a brace inside a string is not nesting), so its memory
is bounded and its time linear in the file's size. A shot stage's sublayers, references and
payloads are checked the same way, recursively, before the stage is composed.
"""

from __future__ import annotations

import mmap
import os
import re
from pathlib import Path

import numpy as np

from usdgaze.errors import ReadError

MAX_NESTING = 200
# Reading a text layer back takes about 14x its size in memory (USD's values, then ours): 128
# MiB stays under 2 GB and holds about 360 000 frames (4 h at 24 fps); write longer as .usdc.
MAX_LAYER_BYTES = 128 * 1024 * 1024
MAX_ASSET_BYTES = 2 * 1024**3  # a character asset or set (meshes) may be far larger
MAX_STACK_LAYERS = 1000  # layers one stage may bring in (sublayers, references, payloads)

# Strings, comments and paths (and escaped quotes inside strings): a 1e6-frame gaze layer
# holds about 1e5; the scan costs a few microseconds each.
MAX_TOKENS = 1_000_000

_QUOTED = re.compile(rb"""["'#/<@]""")
_PATH = re.compile(rb"<[^<>\r\n]*>")
_ASSET = re.compile(rb"@[^@\r\n]*@")
_LINE_END = re.compile(rb"[\r\n]")
_CHUNK = 1 << 22
_STEP = np.zeros(256, dtype=np.int8)
_STEP[list(b"{([")] = 1
_STEP[list(b"})]")] = -1


def _line_end(data, pos: int) -> int:
    m = _LINE_END.search(data, pos)
    return len(data) if m is None else m.start()


def _closing(data, start: int, quote: bytes, multiline: bool) -> tuple[int, int]:
    """(the index just past the string whose text starts at ``start``, after its opening
    quotes, or -1 when it never closes on its line / in the file; the quotes looked at)."""
    pos, steps = start, 0
    while True:
        steps += 1
        j = data.find(quote, pos)
        if j < 0 or (not multiline and _LINE_END.search(data, pos, j) is not None):
            return -1, steps
        k = j  # an odd run of backslashes before the quote escapes it
        while k > start and data[k - 1] == 0x5C:
            k -= 1
        if (j - k) % 2 == 0:
            return j + len(quote), steps
        if steps > MAX_TOKENS:
            return -1, steps
        pos = j + 1


def _brackets(data, a: int, b: int, depth: int) -> tuple[int, int]:
    """(depth after, deepest within) for the plain text ``data[a:b]``. A closing bracket
    never takes the depth below zero (closing first cannot hide nesting that follows).
    Counted with ``bytes.count`` while the walk can neither pass the limit nor reach zero;
    walked exactly (numpy, in chunks of bounded memory) when it might."""
    deepest = depth
    for k in range(a, b, _CHUNK):
        seg = data[k:min(b, k + _CHUNK)]
        opens = seg.count(b"{") + seg.count(b"(") + seg.count(b"[")
        closes = seg.count(b"}") + seg.count(b")") + seg.count(b"]")
        if depth + opens <= MAX_NESTING and depth - closes >= 0:
            deepest = max(deepest, depth + opens)  # an upper bound, good enough below the limit
            depth += opens - closes
        elif opens or closes:
            walk = depth + np.cumsum(_STEP[np.frombuffer(seg, dtype=np.uint8)], dtype=np.int64)
            walk -= np.minimum.accumulate(np.minimum(walk, 0))  # clamped at zero
            deepest = max(deepest, int(walk.max()))
            depth = int(walk[-1])
    return depth, deepest


def nesting_depth(data) -> int:
    """The deepest nesting of braces, brackets and parentheses in USD text ``data``, outside
    strings, comments, paths and asset paths (read as USD's lexer reads them); counting
    stops once past :data:`MAX_NESTING`. ``ReadError``-worthy input raises ``ValueError``."""
    depth = deepest = 0
    pos, n, tokens = 0, len(data), 0
    no_triple = {0x22: False, 0x27: False}  # a triple quote that never closed: none will
    no_block_comment = no_triple_at = False
    quotes_plain_until = -1  # after a string that never closed on its line
    while pos < n and deepest <= MAX_NESTING:
        m = _QUOTED.search(data, pos)
        i = n if m is None else m.start()
        depth, deep = _brackets(data, pos, i, depth)
        deepest = max(deepest, deep)
        if m is None:
            break
        tokens += 1
        if tokens > MAX_TOKENS:
            raise ValueError(f"more than {MAX_TOKENS} strings, comments and paths")
        c = data[i]
        pos = i + 1
        if c == 0x23:  # '#': a comment to the end of the line
            pos = _line_end(data, i)
        elif c == 0x2F:  # '/': '//' or '/* */' comments
            nxt = data[i + 1:i + 2]
            if nxt == b"/":
                pos = _line_end(data, i)
            elif nxt == b"*" and not no_block_comment:
                j = data.find(b"*/", i + 2)
                if j < 0:
                    no_block_comment = True
                else:
                    pos = j + 2
        elif c == 0x3C:  # '<': a path, which may hold the braces of variant selections
            p = _PATH.match(data, i)
            if p is not None:
                pos = p.end()
        elif c == 0x40:  # '@': an asset path, @...@ or @@@...@@@
            if data[i:i + 3] == b"@@@":
                j = -1 if no_triple_at else data.find(b"@@@", i + 3)
                if j < 0:
                    no_triple_at = True
                else:
                    pos = j + 3
            else:
                p = _ASSET.match(data, i)
                if p is not None:
                    pos = p.end()
        elif i > quotes_plain_until:  # a string: '"' or "'", single or triple
            quote = bytes([c])
            if data[i:i + 3] == quote * 3 and not no_triple[c]:
                j, steps = _closing(data, i + 3, quote * 3, multiline=True)
                tokens += steps
                if j >= 0:
                    pos = j
                    continue
                no_triple[c] = True
            j, steps = _closing(data, i + 1, quote, multiline=False)
            tokens += steps
            if j < 0:  # never closes: USD refuses the line; what follows counts as nesting
                quotes_plain_until = _line_end(data, i)
            else:
                pos = j
    return deepest


def _is_text_layer(path: Path) -> bool:
    with open(path, "rb") as handle:
        return handle.read(5) == b"#usda"


def check_file(path: Path, what: str = "", max_bytes: int = MAX_LAYER_BYTES) -> None:
    """One layer: exists, a readable regular file within the size limit, and not nested
    deep enough to crash USD's parser. ``what`` prefixes the message (the layer that
    brought this one in)."""
    where = f"{what}{path}"
    try:
        if not path.exists():
            raise ReadError(f"{where}: file not found")
        if path.is_dir():
            raise ReadError(f"{where}: is a folder, expected a USD layer")
        if not path.is_file():
            raise ReadError(f"{where}: not a regular file")
        if not os.access(path, os.R_OK):
            raise ReadError(f"{where}: no permission to read")
        size = path.stat().st_size
        if size > max_bytes:
            raise ReadError(f"{where}: {size} bytes is larger than a "
                            f"{'gaze layer or shot' if max_bytes == MAX_LAYER_BYTES else 'stage'} "
                            f"may be ({max_bytes} bytes)")
        if size == 0 or not _is_text_layer(path):
            return
        with open(path, "rb") as handle, \
                mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as data:
            deepest = nesting_depth(data)
    except ValueError as exc:
        raise ReadError(f"{where}: {exc}; not a gaze layer or shot") from None
    except OSError as exc:
        raise ReadError(f"{where}: cannot read ({exc.strerror})") from None
    if deepest > MAX_NESTING:
        raise ReadError(f"{where}: nested more than {MAX_NESTING} levels deep (braces, "
                        "brackets or parentheses outside strings); not a gaze layer or shot")


def check_stack(path: Path, max_bytes: int = MAX_LAYER_BYTES) -> None:
    """The root layer and, recursively, every layer it sublayers, references or pays load
    from, before USD composes them (each opened through Sdf only once it passed)."""
    from pxr import Sdf, Tf

    from usdgaze.usd.diagnostics import captured

    seen: set[str] = set()
    todo: list[tuple[Path, str]] = [(Path(path), "")]
    while todo:
        layer_path, what = todo.pop()
        key = os.path.realpath(layer_path)
        if key in seen:
            continue  # a cycle or a layer used twice: checked once
        seen.add(key)
        if len(seen) > MAX_STACK_LAYERS:
            raise ReadError(f"{path}: brings in more than {MAX_STACK_LAYERS} layers")
        check_file(layer_path, what, max_bytes)
        with captured():
            try:
                layer = Sdf.Layer.FindOrOpen(str(layer_path))
            except Tf.ErrorException:
                layer = None
        if layer is None:
            if what:  # the composed stage reports it; the root's reader says why
                continue
            return
        for asset in layer.GetCompositionAssetDependencies():
            asset = str(asset)
            if not asset or "://" in asset or asset.startswith("anon:") or "`" in asset:
                continue
            resolved = Path(layer.ComputeAbsolutePath(asset))
            todo.append((resolved, f"{layer_path.name}: layer @{_short(asset)}@: "))


def _short(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def compose(path: Path, load_all: bool = True, what: str = "stage",
            max_bytes: int = MAX_LAYER_BYTES):
    """``Usd.Stage.Open`` after :func:`check_stack`, with USD's diagnostics caught: an
    error of composition (a missing or unreadable layer, a cycle) is one ``ReadError``
    naming the file, never a console line. ``Tf.ErrorException`` passes to
    the caller, who knows what the file was meant to be."""
    from pxr import Usd

    from usdgaze.usd.diagnostics import captured

    path = Path(path)
    check_stack(path, max_bytes)
    with captured() as found:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll if load_all else Usd.Stage.LoadNone)
    if found.fatal:  # other warnings (an unknown field, say) are dropped, never printed
        more = f" (and {len(found.fatal) - 1} more)" if len(found.fatal) > 1 else ""
        raise ReadError(f"{path}: cannot compose the {what}: {found.first}{more}")
    return stage
