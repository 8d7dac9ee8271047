"""OBJ files read in bulk with numpy: a file of millions of vertices in seconds, in
memory not much more than its arrays.

The file is read in chunks of whole lines. In each, the lines are sorted by keyword
(v, vt, vn, f; the rest, groups, materials, smoothing, comments, is not geometry)
with array operations over its bytes, and each kind's numbers are parsed at once:
decimals as two integers (numpy parses integers four times as fast as floats) joined
exactly, any other number form by numpy's float parser. A face becomes polygons as the
file gives them (quads and larger kept, scene/polygons.py), with one vertex per
distinct (position, texture coordinate, normal) triple its corners use, as trimesh
makes them; a face referring to a position alone uses the position's own vertex.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .meshes import MeshData
from .polygons import triangulate_corners
from .textures import srgb_to_linear

CHUNK_BYTES = 1 << 21  # 2 MiB of lines at a time: its working arrays stay in cache
_SPACE, _NEWLINE, _RETURN, _TAB = 32, 10, 13, 9
_KINDS = {b"v": 1, b"vt": 2, b"vn": 3, b"f": 4}
_POWERS_OF_TEN = 10 ** np.arange(19, dtype=np.int64)
_BEFORE_THE_FIRST = -(2**30)  # a negative index reaching past the file's first vertex
_BLANKS_TO_SPACE = np.arange(256, dtype=np.uint8)  # a byte table: tab, CR, LF -> space
_BLANKS_TO_SPACE[[_TAB, _RETURN, _NEWLINE]] = _SPACE


@dataclass
class _Parsed:
    """What the chunks so far held: each kind's values and their lines' value counts,
    each chunk's face corners as three int32 columns of 0-based indices (position,
    texture coordinate, normal; -1 absent, None where the chunk has none of a kind)
    and each face's corner count."""

    values: dict[int, list[np.ndarray]] = field(default_factory=lambda: {1: [], 2: [], 3: []})
    widths: dict[int, list[np.ndarray]] = field(default_factory=lambda: {1: [], 2: [], 3: []})
    counts: list[int] = field(default_factory=lambda: [0, 0, 0])  # v, vt, vn lines so far
    corners: list[list[np.ndarray | None]] = field(default_factory=list)
    sizes: list[np.ndarray] = field(default_factory=list)


def read_obj(path: Path) -> MeshData:
    """An OBJ file's geometry: positions (vertex colours where every `v` line has
    r g b after x y z), texture coordinates (t = 1 - v), normals, faces; polygons of
    four or more corners kept as Polygons. A malformed line is an error naming it."""
    parsed = _Parsed()
    line = 1  # the number of the chunk's first line, for errors
    with path.open("rb") as file:
        carry = b""
        while True:
            block = file.read(CHUNK_BYTES)
            data = carry + block
            if block:
                cut = data.rfind(b"\n") + 1
                data, carry = data[:cut], data[cut:]
                if not data:  # a line longer than a chunk: read on
                    continue
            elif not data:
                break
            else:
                carry = b""
                data += b"\n"
            line += _parse_chunk(data, parsed, path, line)
            if not block:
                break
    return _mesh(parsed, path)


def _parse_chunk(data: bytes, parsed: _Parsed, path: Path, first_line: int) -> int:
    """Parse whole lines (`data` ends with a newline) into `parsed`; returns their count."""
    raw = np.frombuffer(data, np.uint8)
    ends = np.flatnonzero(raw == _NEWLINE)
    starts = np.concatenate([[0], ends[:-1] + 1])
    # the keyword: the line's first bytes up to a space or tab
    padded = np.concatenate([raw, np.zeros(3, np.uint8)])
    b0, b1, b2 = (padded[starts + k] for k in range(3))
    blank = lambda b: (b == _SPACE) | (b == _TAB) | (b == _NEWLINE) | (b == _RETURN)  # noqa: E731
    kind = np.zeros(len(starts), np.uint8)
    kind[(b0 == ord("v")) & blank(b1)] = 1
    kind[(b0 == ord("v")) & (b1 == ord("t")) & blank(b2)] = 2
    kind[(b0 == ord("v")) & (b1 == ord("n")) & blank(b2)] = 3
    kind[(b0 == ord("f")) & blank(b1)] = 4
    indented = blank(b0) & (b0 != _NEWLINE) & (b0 != _RETURN)
    lead = np.zeros(len(starts), np.int64)  # blanks before the keyword
    if indented.any():  # "  v 1 2 3": keywords after blanks, line by line
        for number in np.flatnonzero(indented):
            line = data[starts[number]:ends[number]]
            word = line.split(maxsplit=1)
            if word and word[0] in _KINDS:
                kind[number] = _KINDS[word[0]]
                lead[number] = len(line) - len(line.lstrip())
    line_of = {k: np.flatnonzero(kind == k) for k in (1, 2, 3, 4)}
    for k in (1, 2, 3):
        if line_of[k].size:
            text, begin = _line_bytes(raw, kind, starts, ends, line_of[k], lead, 1 + (k > 1))
            values, widths = _numbers(text, begin, data, starts, ends, line_of[k], path,
                                      first_line)
            parsed.values[k].append(values)
            parsed.widths[k].append(widths)
    if line_of[4].size:
        text, begin = _line_bytes(raw, kind, starts, ends, line_of[4], lead, 1)
        _faces(text, begin, kind, parsed, data, starts, ends, line_of[4], path, first_line)
    for k in (1, 2, 3):
        parsed.counts[k - 1] += line_of[k].size
    return len(starts)


def _line_bytes(raw: np.ndarray, kind: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                lines: np.ndarray, lead: np.ndarray, keyword: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """The bytes of the chosen lines (`lines`, all of one `kind`), one after another,
    their keyword (`keyword` letters after `lead` blanks) and every blank turned to a
    space; and where each line begins in them."""
    first, last = lines[0], lines[-1]
    if last - first + 1 == lines.size:  # one run of lines, as files mostly hold them
        text = raw[starts[first]:ends[last] + 1].copy()
        begin = starts[lines] - starts[first]
    else:
        text = raw[np.repeat(kind == kind[first], ends - starts + 1)]
        lengths = ends[lines] - starts[lines] + 1
        begin = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    text[begin[1:] - 1] = _SPACE  # the newlines
    text[-1] = _SPACE
    if np.count_nonzero(text < _SPACE):  # tabs, carriage returns: spaces too
        text = _BLANKS_TO_SPACE[text]
    for k in range(keyword):
        text[begin + lead[lines] + k] = _SPACE
    text[begin] = _SPACE  # every line starts with a space: no token runs across two
    return text, begin


def _tokens(text: np.ndarray, begin: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the space-separated tokens of `text` start and end, and how many each line
    holds (each line starts and ends with a space, so none runs across two)."""
    filled = text != _SPACE
    token_start = np.flatnonzero(filled[1:] > filled[:-1]) + 1
    token_end = np.flatnonzero(filled[:-1] > filled[1:]) + 1
    per_line = np.diff(np.searchsorted(token_start, np.concatenate([begin, [text.size]])))
    return token_start, token_end, per_line


def _numbers(text, begin, data, starts, ends, lines, path, first_line
             ) -> tuple[np.ndarray, np.ndarray]:
    """Every number of the lines in `text` as float64, and how many each line has; the
    other arguments name a bad line in the error."""
    token_start, token_end, per_line = _tokens(text, begin)
    values = _decimals(text, token_start, token_end)
    if values is None:
        try:
            values = np.fromstring(text.tobytes(), dtype=np.float64, sep=" ")
        except ValueError:
            values = None
    if values is None or values.size != token_start.size:
        _raise_at_bad_line(data, starts, ends, lines, float, path, first_line)
    return values, per_line


def _decimals(text: np.ndarray, token_start: np.ndarray, token_end: np.ndarray
              ) -> np.ndarray | None:
    """Tokens that are all plain decimals (an optional '-', digits, '.', digits: what
    exporters write), parsed as two integers and joined exactly: the integer of all
    their digits (below 2**53) over a power of ten, one correctly rounded division, as
    a float parser's result. None where any token has another form."""
    if not token_start.size:
        return np.zeros(0)
    dots = np.flatnonzero(text == ord("."))
    if (dots.size != token_start.size or not ((token_start < dots) & (dots < token_end - 1)
                                              ).all() or (token_end - token_start > 17).any()):
        return None
    lead = text[token_start]
    signed = (lead == ord("-")) | (lead == ord("+"))
    if (text[token_start[signed] + 1] == ord(".")).any():  # "-.5"
        return None
    text[dots] = _SPACE  # two integers: the whole part and the fraction's digits
    try:
        parts = np.fromstring(text.tobytes(), dtype=np.int64, sep=" ")
    except ValueError:  # another character: not a plain decimal
        parts = None
    text[dots] = ord(".")
    if parts is None or parts.size != 2 * token_start.size:
        return None
    whole, fraction = np.abs(parts[0::2]), parts[1::2]
    if (fraction < 0).any():
        return None
    digits = token_end - dots - 1
    mantissa = whole * _POWERS_OF_TEN[digits] + fraction
    if (mantissa >= 2 ** 53).any():
        return None
    values = mantissa.astype(np.float64) / _POWERS_OF_TEN[digits]
    np.negative(values, out=values, where=lead == ord("-"))
    return values


def _faces(text, begin, kind, parsed, data, starts, ends, lines, path, first_line) -> None:
    """The `f` lines in `text` into `parsed`: forms v, v/vt, v//vn, v/vt/vn (one form
    within a face, any across faces), negative indices counted back from the vertices
    defined before the line."""
    _, _, corners = _tokens(text, begin)
    slash = np.flatnonzero(text == ord("/"))
    # slashes and '//' per line, counted from their positions (none in "f 1 2 3" files)
    slashes = np.bincount(np.searchsorted(begin, slash, "right") - 1, minlength=begin.size)
    double = slash[1:][np.diff(slash) == 1]
    doubles = np.bincount(np.searchsorted(begin, double, "right") - 1, minlength=begin.size)
    # numbers a corner holds and where its vt and vn are among them (-1: absent)
    plain, vt_only = slashes == 0, (slashes == corners) & (doubles == 0)
    vn_only, both = (slashes == 2 * corners) & (doubles == corners), \
        (slashes == 2 * corners) & (doubles == 0)
    width = np.select([plain, vt_only, vn_only, both], [1, 2, 2, 3], 0)
    vt_at = np.select([vt_only, both], [1, 1], -1)
    vn_at = np.select([vn_only, both], [1, 2], -1)
    text[slash] = _SPACE
    try:
        ints = np.fromstring(text.tobytes(), dtype=np.int64, sep=" ")
    except ValueError:
        ints = None
    if (ints is None or (width == 0).any() or (corners < 3).any()
            or ints.size != (corners * width).sum() or (ints == 0).any()):
        _raise_at_bad_line(data, starts, ends, lines, int, path, first_line)
    if (width == 1).all():  # "f a b c ...": the numbers are the corners
        columns = [ints, None, None]
    else:
        corner_line = np.repeat(np.arange(lines.size), corners)
        at = np.cumsum(np.concatenate([[0], width[corner_line][:-1]]))
        columns = [ints[at], None, None]
        for k, offset in ((1, vt_at), (2, vn_at)):
            present = offset[corner_line] >= 0
            if present.any():  # 0 where absent (OBJ counts from 1)
                columns[k] = np.zeros(corner_line.size, np.int64)
                columns[k][present] = ints[at[present] + offset[corner_line][present]]
    for k, column in enumerate(columns):
        if column is None:
            continue
        negative = column < 0
        if negative.any():  # relative to the vertices of its kind defined before the line
            line = np.repeat(lines, corners)[negative]
            resolved = column[negative] + parsed.counts[k] + np.cumsum(kind == k + 1)[line] + 1
            column[negative] = np.where(resolved >= 1, resolved, _BEFORE_THE_FIRST)
        column -= 1  # 0-based, -1 absent
        if column.size and column.max() >= 2**31:
            raise ValueError(f"{path}: a face refers to {('v', 'vt', 'vn')[k]} "
                             f"{column.max() + 1}, past what int32 indices hold")
        columns[k] = column.astype(np.int32)
    parsed.corners.append(columns)
    parsed.sizes.append(corners.astype(np.int32))


def _raise_at_bad_line(data, starts, ends, lines, kind, path, first_line) -> None:
    """The error for the first of the chosen lines that does not parse as its kind."""
    for number in lines:
        text = data[starts[number]:ends[number]].decode("utf-8", "replace")
        fields = text.split()[1:]
        try:
            if kind is float:
                [float(x) for x in fields]
                continue
            refs = [part for ref in fields for part in ref.split("/")]
            if len(fields) < 3:
                raise ValueError(f"a face of {len(fields)} corners (at least 3 needed)")
            if any(p and int(p) == 0 for p in refs):
                raise ValueError("face index 0 (OBJ counts from 1)")
            [int(p) for p in refs if p]
            forms = {ref.count("/") + ("//" in ref) for ref in fields}
            if len(forms) > 1:
                raise ValueError("corners of different forms (v, v/vt, v//vn, v/vt/vn)")
        except ValueError as exc:
            raise ValueError(f"{path}: line {first_line + number}: cannot be read "
                             f"({exc}): {text.strip()[:80]!r}") from None
    raise ValueError(f"{path}: cannot be read as a mesh (lines from {first_line})")


def _mesh(parsed: _Parsed, path: Path) -> MeshData:
    def joined(k: int, columns: int) -> tuple[np.ndarray, np.ndarray]:
        values = np.concatenate(parsed.values[k]) if parsed.values[k] else np.zeros(0)
        widths = np.concatenate(parsed.widths[k]) if parsed.widths[k] else np.zeros(0, int)
        if (widths < columns).any():
            raise ValueError(f"{path}: a {('v', 'vt', 'vn')[k - 1]} line with "
                             f"{widths.min()} numbers; {columns} needed")
        return values, (np.cumsum(widths) - widths).astype(np.int64)

    v, v_first = joined(1, 3)
    positions = v[v_first[:, None] + np.arange(3)]
    widths = np.concatenate(parsed.widths[1]) if parsed.widths[1] else np.zeros(0, int)
    colors = None
    if widths.size and (widths >= 6).all():  # "v x y z r g b": 0-1 sRGB colours
        colors = srgb_to_linear(np.clip(v[v_first[:, None] + np.arange(3, 6)], 0, 1))
    if not parsed.corners:
        raise ValueError(f"{path}: holds no triangle mesh")
    sizes = np.concatenate(parsed.sizes)
    counts = (len(positions), sum(map(len, parsed.widths[2])), sum(map(len, parsed.widths[3])))

    def column(k: int) -> np.ndarray | None:
        """Corner column k over every chunk, or None unless every corner has one."""
        parts = [c[k] for c in parsed.corners]
        if any(p is None for p in parts):
            return None
        joined = np.concatenate(parts)
        return joined if (joined >= 0).all() else None

    refs = [column(k) for k in range(3)]
    for k, name in enumerate(("v", "vt", "vn")):
        parts = [c[k] for c in parsed.corners if c[k] is not None and c[k].size]
        if not parts:
            continue
        low, high = min(int(p.min()) for p in parts), max(int(p.max()) for p in parts)
        if low < (0 if k == 0 else -1):
            raise ValueError(f"{path}: a face refers to a {name} before the file's first")
        if high >= counts[k]:
            raise ValueError(f"{path}: a face refers to {name} {high + 1}; the file has "
                             f"{counts[k]}")
    has_vt, has_vn = refs[1] is not None, refs[2] is not None
    uv = normals = None
    if not has_vt and not has_vn:
        corners, source = refs[0], None
        used = np.zeros(len(positions), bool)
        used[corners] = True
        if not used.all():  # vertices no face uses are dropped, as trimesh drops them
            source = np.flatnonzero(used)
            corners = (np.cumsum(used) - 1)[corners]
    else:  # one vertex per distinct triple, in (v, vt, vn) order
        unused = np.zeros(len(refs[0]), np.int32)
        keep = np.column_stack([refs[0], refs[1] if has_vt else unused,
                                refs[2] if has_vn else unused])
        keys, corners = np.unique(keep, axis=0, return_inverse=True)
        corners = corners.reshape(-1)
        source = keys[:, 0]
        if has_vt:
            vt, vt_first = joined(2, 2)
            raw_uv = vt[vt_first[keys[:, 1], None] + np.arange(2)]
            uv = np.column_stack([raw_uv[:, 0], 1.0 - raw_uv[:, 1]])  # OBJ's v points up
        if has_vn:
            vn, vn_first = joined(3, 3)
            normals = vn[vn_first[keys[:, 2], None] + np.arange(3)]
    if source is not None:
        positions = positions[source]
        colors = None if colors is None else colors[source]
    corners = corners.astype(np.int32)
    if (sizes == 3).all():
        return MeshData(positions, corners.reshape(-1, 3), normals, uv, colors)
    triangles, record = triangulate_corners(positions, corners, sizes, f"{path}: faces")
    return MeshData(positions, triangles, normals, uv, colors, record)
