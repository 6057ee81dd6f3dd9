"""The names of the symbols a compiled object file defines, read from its symbol table.

numba's cache holds each kernel as machine code and, beside it, the LLVM bitcode of the same
module, which it parses on every load only to list the symbols the code defines (and to
keep a module for a later compile to link against). The object file's own symbol table
lists the same names; reading it is a scan of a few kilobytes. ELF64, little-endian (Linux
on x86-64 and AArch64); any other format gives None, and numba's own path serves.
"""
from __future__ import annotations

import struct

SHT_SYMTAB = 2
SHN_UNDEF = 0
STT_SECTION, STT_FILE = 3, 4
_HEADER = struct.Struct("<IIQQQQIIQQ")     # Elf64_Shdr
_SYMBOL = struct.Struct("<IBBHQQ")         # Elf64_Sym


def defined_symbols(data: bytes) -> frozenset[str] | None:
    """The names of the functions and data an ELF64 little-endian object file defines
    (every symbol of its symbol tables with a section, local ones too, but for section and
    file symbols), or None when ``data`` is not such a file or its tables do not read.

    Parameters
    ----------
    data : bytes
        The object file.

    Returns
    -------
    frozenset of str, or None
    """
    try:
        return _read(bytes(data))
    except (struct.error, IndexError, ValueError, UnicodeDecodeError):
        return None


def _read(data: bytes) -> frozenset[str] | None:
    if data[:4] != b"\x7fELF" or data[4:6] != b"\x02\x01":     # ELFCLASS64, ELFDATA2LSB
        return None
    shoff, = struct.unpack_from("<Q", data, 0x28)
    entsize, count = struct.unpack_from("<HH", data, 0x3A)
    if entsize != _HEADER.size or count == 0 or shoff + count * entsize > len(data):
        return None
    sections = [_HEADER.unpack_from(data, shoff + i * entsize) for i in range(count)]
    names = set()
    for _, kind, _, _, offset, size, link, _, _, symsize in sections:
        if kind != SHT_SYMTAB:
            continue
        if symsize != _SYMBOL.size or offset + size > len(data):
            return None
        strings = sections[link][4]
        for k in range(size // symsize):
            name, info, _, section, _, _ = _SYMBOL.unpack_from(data, offset + k * symsize)
            if section == SHN_UNDEF or (info & 0xF) in (STT_SECTION, STT_FILE) or name == 0:
                continue
            start = strings + name
            names.add(data[start:data.index(b"\0", start)].decode())
    return frozenset(names)
