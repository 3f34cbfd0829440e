"""The generated files are up to date, and the C header compiles warning-free with values matching the map."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from plazer import codegen
from plazer.regmap import REGMAP, Access

ROOT = Path(__file__).resolve().parents[2]
HEADER = ROOT / "firmware" / "include" / "plazer_regs.h"


def test_generated_files_are_not_stale() -> None:
    assert codegen.stale() == [], "run: python -m plazer.codegen"
    assert subprocess.run([sys.executable, "-m", "plazer.codegen", "--check"], cwd=ROOT).returncode == 0


def test_check_fails_on_a_stale_file(tmp_path: Path) -> None:
    (tmp_path / "firmware" / "include").mkdir(parents=True)
    (tmp_path / "docs").mkdir()
    codegen.write(tmp_path)
    assert codegen.stale(tmp_path) == []
    h = tmp_path / codegen.HEADER
    h.write_text(h.read_text().replace("0x504c5a52u", "0x504c5a53u"))
    assert codegen.stale(tmp_path) == [codegen.HEADER]


def _c_program() -> str:
    lines = ['#include <stdio.h>', '#include "plazer_regs.h"', "int main(void)", "{"]
    for r in REGMAP.registers:
        lines.append(f'\tprintf("{r.name} %u %u\\n", (unsigned)PLAZER_{r.name}_ADDR, (unsigned)PLAZER_{r.name}_RESET);')
        for f in r.fields:
            p = f"PLAZER_{r.name}_{f.name}"
            lines.append(f'\tprintf("{r.name}.{f.name} %u %u %u\\n", (unsigned){p}_OFFSET, (unsigned){p}_SIZE,'
                         f" (unsigned){p}_MASK);")
            if f.width < 32:
                n = f"plazer_{r.name.lower()}_{f.name.lower()}"
                lines.append(f'\tprintf("X {r.name}.{f.name} %u %u\\n", (unsigned){n}_extract(0xFFFFFFFFu),'
                             f" (unsigned){n}_replace(0u, 0xFFFFFFFFu));")
    for w in REGMAP.windows:
        lines.append(f'\tprintf("{w.name} %u %u\\n", (unsigned)PLAZER_{w.name}_ADDR, (unsigned)PLAZER_{w.name}_WORDS);')
    for name in REGMAP.constants:
        lines.append(f'\tprintf("C {name} %u\\n", (unsigned)PLAZER_{name});')
    lines.append('\tprintf("W %u\\n", (unsigned)plazer_pixel_words(641u, 479u));')
    lines += ["\treturn 0;", "}"]
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("std", ["c99", "c11"])
def test_header_compiles_strictly_and_matches_the_map(tmp_path: Path, std: str) -> None:
    src = tmp_path / "t.c"
    src.write_text(_c_program())
    exe = tmp_path / "t"
    subprocess.run(["gcc", f"-std={std}", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion",
                    "-Wshadow", "-Wcast-qual", f"-I{HEADER.parent}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    text = "\n".join(out)
    for r in REGMAP.registers:
        assert f"{r.name} {r.offset} {r.reset}" in text
        for f in r.fields:
            assert f"{r.name}.{f.name} {f.lsb} {f.width} {f.mask}" in text
            if f.width < 32:
                assert f"X {r.name}.{f.name} {f.max} {f.mask}" in text
    for w in REGMAP.windows:
        assert f"{w.name} {w.offset} {w.words}" in text
    for name, v in REGMAP.constants.items():
        assert f"C {name} {v}" in text
    assert f"W {(641 * 479 * 3 + 3) // 4}" in text


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_header_compiles_as_cpp(tmp_path: Path) -> None:
    src = tmp_path / "t.cpp"
    src.write_text('#include "plazer_regs.h"\nint main() { return (int)plazer_ctrl_start_extract(1u) - 1; }\n')
    subprocess.run(["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", f"-I{HEADER.parent}", str(src),
                    "-o", str(tmp_path / "t")], check=True)
    assert any(f.access is Access.PULSE for f in REGMAP["CTRL"].fields)
