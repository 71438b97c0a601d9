"""versions()["cpu"] tells apart the machines whose kernels differ (AVX2 against AVX-512)."""

from hiercontrol.versions import _cpu, versions

_INFO = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2 {extra}fma\n"


def test_cpu_names_the_widest_vector_set(monkeypatch):
    monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
    assert _cpu(_INFO.format(extra="")).startswith("AMD EPYC (")
    assert _cpu(_INFO.format(extra="")).endswith(", avx2)")
    assert _cpu(_INFO.format(extra="avx512f avx512dq ")).endswith(", avx512f)")
    assert _cpu(_INFO.format(extra="")) != _cpu(_INFO.format(extra="avx512f "))


def test_cpu_records_a_forced_openblas_kernel(monkeypatch):
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Haswell")
    assert _cpu(_INFO.format(extra="avx512f ")).endswith(", avx512f, OPENBLAS_CORETYPE=Haswell)")


def test_cpu_without_cpuinfo_still_names_the_machine(monkeypatch):
    monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
    assert _cpu("") and "(" in _cpu("")
    assert isinstance(versions()["cpu"], str)
