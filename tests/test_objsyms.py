"""The symbols an object file defines, read from its symbol table: an object emitted by LLVM
for a module of known definitions and declarations, against the names the module defines."""
import llvmlite.binding as ll
import pytest

from fusionstereo.matching.objsyms import defined_symbols

IR = """
@counter = global i64 0
@table = internal constant [2 x i32] [i32 1, i32 2]
declare i64 @elsewhere(i64)
define i64 @exported(i64 %x) {
  %y = call i64 @elsewhere(i64 %x)
  %z = call i64 @helper(i64 %y)
  ret i64 %z
}
define internal i64 @helper(i64 %x) noinline {
  %p = getelementptr [2 x i32], [2 x i32]* @table, i64 0, i64 1
  %v = load i32, i32* %p
  %w = sext i32 %v to i64
  %s = add i64 %x, %w
  store i64 %s, i64* @counter
  ret i64 %s
}
"""


@pytest.fixture(scope="module")
def object_code():
    ll.initialize_native_target()
    ll.initialize_native_asmprinter()
    target = ll.Target.from_default_triple()
    if not target.triple.startswith(("x86_64", "aarch64")) or "linux" not in target.triple:
        pytest.skip(f"no ELF64 little-endian objects on {target.triple}")
    module = ll.parse_assembly(IR)
    module.verify()
    return target.create_target_machine(codemodel="default").emit_object(module)


def test_defined_symbols_are_the_modules_definitions(object_code):
    assert defined_symbols(object_code) == {"counter", "table", "exported", "helper"}


def test_an_object_of_another_format_or_cut_short_reads_as_none(object_code):
    assert defined_symbols(b"\xcf\xfa\xed\xfe" + object_code[4:]) is None     # Mach-O's magic
    assert defined_symbols(object_code[:40]) is None
    assert defined_symbols(b"") is None
