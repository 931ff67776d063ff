"""Read a .blend file's blocks and its SDNA (the struct layouts it was written with), to say
which struct field each differing byte of two files belongs to.

Formats: Blender 4.x ("BLENDER-v4xx": 24-byte block headers) and 5.0 ("BLENDER17-01v0500":
32-byte headers). Both files must be little-endian with 8-byte pointers, as every
Blender on x86-64 and arm64 writes them.
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path

# What Blender writes from the running process rather than from the data: the session UIDs it
# numbers IDs and pose channels with (they count up from the process's start, so a file's depend
# on what the process opened before), screen edges' vertex pointers (not remapped on write), and
# the uninitialised bytes after the end of FileGlobal's colour-space name and in its padding.
PROCESS_FIELDS = re.compile(r"\.id\.session_uid$|\.session_uid\.uid_$|^ScrEdge\.\*v[12]$"
                            r"|^FileGlobal\.(colorspace_scene_linear_name\[64\]|_pad\d*\[\d+\])$")


@dataclass
class Block:
    code: bytes
    sdna: int
    count: int
    old: int
    data: bytes


@dataclass
class Field:
    type: str
    name: str          # as in the SDNA: "*next", "name[64]", "(*func)()"
    offset: int
    size: int
    pointer: bool
    element: int       # the size of one array element (== size when not an array)


def read_blocks(path: str | Path) -> list[Block]:
    data = Path(path).read_bytes()
    if data.startswith(b"BLENDER17"):
        offset, head, unpack = 17, 32, lambda o: struct.unpack_from("<4siQqq", data, o)       # code sdna old len nr
        order = (0, 1, 4, 2, 3)
    elif data.startswith(b"BLENDER-v"):
        offset, head, unpack = 12, 24, lambda o: struct.unpack_from("<4siQii", data, o)       # code len old sdna nr
        order = (0, 3, 4, 2, 1)
    else:
        raise ValueError(f"{path}: not an uncompressed little-endian 64-bit .blend file")
    blocks = []
    while offset < len(data):
        raw = unpack(offset)
        code, sdna, count, old, length = (raw[i] for i in order)
        blocks.append(Block(code, sdna, count, old, data[offset + head: offset + head + length]))
        if code == b"ENDB":
            break
        offset += head + length
    return blocks


class SDNA:
    """The struct layouts of a file (its DNA1 block)."""

    def __init__(self, blocks: list[Block]) -> None:
        dna = next(b.data for b in blocks if b.code == b"DNA1")
        pos = 8                                     # "SDNA" "NAME"
        names, pos = self._strings(dna, pos)
        pos = self._align(pos) + 4                  # "TYPE"
        types, pos = self._strings(dna, pos)
        pos = self._align(pos) + 4                  # "TLEN"
        lengths = struct.unpack_from(f"<{len(types)}h", dna, pos)
        pos = self._align(pos + 2 * len(types)) + 4  # "STRC"
        (n_structs,) = struct.unpack_from("<i", dna, pos)
        pos += 4
        self.types, self.lengths, self.structs = types, lengths, []
        self.by_type: dict[str, int] = {}
        for s in range(n_structs):
            type_index, n_fields = struct.unpack_from("<hh", dna, pos)
            pairs = struct.unpack_from(f"<{2 * n_fields}h", dna, pos + 4)
            pos += 4 + 4 * n_fields
            fields, offset = [], 0
            for t, n in zip(pairs[0::2], pairs[1::2]):
                name = names[n]
                pointer = name.startswith("*") or name.startswith("(*")
                element = 8 if pointer else lengths[t]
                dims = [int(d) for d in re.findall(r"\[(\d+)\]", name)]
                size = element
                for d in dims:
                    size *= d
                fields.append(Field(types[t], name, offset, size, pointer, element))
                offset += size
            self.structs.append((types[type_index], fields))
            self.by_type[types[type_index]] = s

    @staticmethod
    def _strings(data: bytes, pos: int) -> tuple[list[str], int]:
        (count,) = struct.unpack_from("<i", data, pos)
        pos += 4
        out = []
        for _ in range(count):
            end = data.index(b"\0", pos)
            out.append(data[pos:end].decode("latin-1"))
            pos = end + 1
        return out, pos

    @staticmethod
    def _align(pos: int) -> int:
        return (pos + 3) & ~3

    def field_path(self, struct_index: int, offset: int) -> tuple[str, Field | None]:
        """'Struct.field.subfield' holding byte ``offset`` of one instance, and the innermost field."""
        name, fields = self.structs[struct_index]
        for f in fields:
            if f.offset <= offset < f.offset + f.size:
                inner = offset - f.offset
                if not f.pointer and f.type in self.by_type:
                    sub, leaf = self.field_path(self.by_type[f.type], inner % f.element)
                    return f"{name}.{f.name}.{sub.split('.', 1)[1]}", leaf
                return f"{name}.{f.name}", f
        return f"{name}.<padding>", None


def differing_fields(a: str | Path, b: str | Path, addresses: bool = True) -> dict[str, int]:
    """{'Struct.field': differing bytes} between two files with the same blocks in the same
    order (same codes, struct types, counts and lengths, and with ``addresses`` the same block
    addresses); ValueError when the blocks themselves differ.

    Blender 5.0 writes stable block addresses; 4.x writes its memory addresses, so every
    pointer differs between processes there (compare with ``addresses=False`` and allow
    ``is_pointer`` fields)."""
    blocks_a, blocks_b = read_blocks(a), read_blocks(b)
    shape = lambda bl: [(x.code, x.sdna, x.count, x.old if addresses else 0, len(x.data)) for x in bl]  # noqa: E731
    if shape(blocks_a) != shape(blocks_b):
        raise ValueError("the files have different blocks")
    sdna = SDNA(blocks_a)
    out: dict[str, int] = {}
    for x, y in zip(blocks_a, blocks_b):
        if x.data == y.data:
            continue
        if x.code == b"DNA1":
            raise ValueError("the files were written with different struct layouts")
        size = len(x.data) // max(x.count, 1)
        raw = size != sum(f.size for f in sdna.structs[x.sdna][1])     # raw bytes (strings, arrays)
        for i in (k for k in range(len(x.data)) if x.data[k] != y.data[k]):
            path = "<raw>" if raw else sdna.field_path(x.sdna, i % size)[0]
            out[path] = out.get(path, 0) + 1
    return out



def is_pointer(path: str) -> bool:
    """A field path whose last part is a pointer ('bScreen.*newv', 'Foo.(*func)()')."""
    last = path.rsplit(".", 1)[-1]
    return last.startswith("*") or last.startswith("(*")
