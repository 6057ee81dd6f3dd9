"""A cold start pays only for what it uses: listing plugins imports no numba, statistics or
plotting, a match binds only the kernels of the stages it runs, and numba's deferred kernels
compute what numba's own would. Each check runs in a new process, where nothing is imported yet."""
import json
import os
import subprocess
import sys
import textwrap

HEAVY = ("numba", "scipy", "skimage", "statsmodels", "pandas", "optuna", "matplotlib", "cma",
         "plyfile")


def run_python(code: str, cwd=None) -> dict:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, cwd=cwd)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_listing_plugins_imports_no_heavy_library():
    """The registry imports every plugin module; ``fusionstereo plugins`` reads each plugin's
    parameter table. Neither may import numba, scipy, the statistics or the plotting."""
    got = run_python(f"""
        import io, json, sys
        from contextlib import redirect_stdout
        from fusionstereo.cli import main
        from fusionstereo.plugin.registry import get_registry
        with redirect_stdout(io.StringIO()) as listed:
            code = main(["plugins"])
        described = [p.describe() for p in get_registry().all()]
        print(json.dumps({{"code": code, "listed": listed.getvalue(), "n": len(described),
                          "failures": [f.line() for f in get_registry().failures()],
                          "heavy": [m for m in {HEAVY!r} if m in sys.modules]}}))
    """)
    assert got["code"] == 0 and got["failures"] == []
    assert got["n"] > 50 and "census" in got["listed"] and "desirability" in got["listed"]
    assert got["heavy"] == []


def test_a_match_binds_only_the_kernels_of_its_stages():
    """The default pipeline on a small pair: its kernels become numba's, those of costs it
    does not run (NMI) stay deferred, and no statistics or plotting library is imported."""
    got = run_python("""
        import json, sys
        import numpy as np
        from fusionstereo import match
        from fusionstereo.matching import jit
        rng = np.random.default_rng(0)
        left = rng.random((40, 64, 3), dtype=np.float32)
        right = np.roll(left, -3, axis=1)
        d = match(left, right, disparities=(0, 7)).values
        print(json.dumps({"median": float(np.nanmedian(d[:, 10:50])),
                          "pending": sorted(jit._PENDING),
                          "heavy": [m for m in ("statsmodels", "pandas", "optuna", "matplotlib",
                                                "cma", "plyfile", "scipy.linalg")
                                    if m in sys.modules]}))
    """)
    assert got["median"] == 3.0
    assert "fusionstereo_plugins.cost.nmi_kernels" in got["pending"]
    assert "fusionstereo_plugins.selector.sgm" not in got["pending"]
    assert got["heavy"] == []


def test_deferred_kernels_compute_what_numba_computes(tmp_path):
    """Two modules of deferred kernels: one calls the other's by name and as an attribute of
    its module, in a parallel loop. Nothing imports numba until the first call; then each
    is numba's dispatcher, prange is numba's, and the sums are exact."""
    (tmp_path / "kern_a.py").write_text(textwrap.dedent("""
        from fusionstereo.matching.jit import njit

        @njit(cache=True)
        def square(x):
            return x * x
    """))
    (tmp_path / "kern_b.py").write_text(textwrap.dedent("""
        import numpy as np
        import kern_a
        from kern_a import square
        from fusionstereo.matching.jit import njit, prange

        @njit(cache=True, parallel=True)
        def total(a):
            s = 0.0
            for i in prange(a.size):
                s += square(a[i]) + kern_a.square(1.0)
            return s
    """))
    got = run_python("""
        import json, sys
        import numpy as np
        import kern_b
        before = "numba" in sys.modules
        value = kern_b.total(np.arange(1000, dtype=np.float64))
        import numba
        from numba.core.registry import CPUDispatcher
        print(json.dumps({"before": before, "value": value,
                          "dispatcher": isinstance(kern_b.__dict__["total"], CPUDispatcher),
                          "callee": isinstance(kern_b.__dict__["square"], CPUDispatcher),
                          "prange": kern_b.__dict__["prange"] is numba.prange,
                          "parallel": kern_b.total.targetoptions.get("parallel") is True}))
    """, cwd=tmp_path)
    assert got["before"] is False
    assert got["value"] == sum(float(i * i) for i in range(1000)) + 1000.0
    assert got["dispatcher"] and got["callee"] and got["prange"] and got["parallel"]


def test_numbas_set_up_freezes_its_objects_and_lets_openmp_threads_sleep():
    """After load_numba: numba's objects are out of the collector's walks (frozen), its
    parallel loops' threads wait asleep unless the caller chose otherwise, and the set-up
    left scipy.linalg unimported."""
    code = """
        import gc, json, os, sys
        from fusionstereo.matching import jit
        before = gc.get_freeze_count()
        jit.load_numba()
        print(json.dumps({"frozen": gc.get_freeze_count() - before,
                          "policy": os.environ.get("OMP_WAIT_POLICY"),
                          "linalg": "scipy.linalg" in sys.modules}))
    """
    got = run_python(code)
    assert got["frozen"] > 50_000 and got["policy"] == "PASSIVE" and not got["linalg"]
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, env={**os.environ, "OMP_WAIT_POLICY": "ACTIVE"})
    assert json.loads(out.stdout.strip().splitlines()[-1])["policy"] == "ACTIVE", out.stderr


def test_a_kernel_calling_blas_runs_after_the_set_up_left_scipy_linalg_out(tmp_path):
    """numba's set-up checks for BLAS by importing scipy.linalg.cython_blas, which the set-up
    here answers without scipy.linalg: a kernel that calls np.dot and np.linalg.solve still
    compiles and gives NumPy's answers, importing the real module itself."""
    (tmp_path / "kern_blas.py").write_text(textwrap.dedent("""
        import numpy as np
        from fusionstereo.matching.jit import njit

        @njit(cache=True)
        def dot_solve(a, b, m, y):
            return np.dot(a, b), np.linalg.solve(m, y)
    """))
    got = run_python("""
        import json, sys
        import numpy as np
        import kern_blas
        from fusionstereo.matching import jit
        jit.load_numba()
        before = "scipy.linalg" in sys.modules
        a, b = np.arange(6.0).reshape(2, 3), np.array([1.0, -2.0, 0.5])
        m, y = np.array([[2.0, 1.0], [1.0, 3.0]]), np.array([1.0, 2.0])
        d, x = kern_blas.dot_solve(a, b, m, y)
        print(json.dumps({"before": before, "dot": (d - a @ b).tolist(),
                          "solve": (x - np.linalg.solve(m, y)).tolist(),
                          "real": hasattr(sys.modules["scipy.linalg.cython_blas"], "__pyx_capi__")}))
    """, cwd=tmp_path)
    assert got["before"] is False
    assert max(map(abs, got["dot"] + got["solve"])) < 1e-12
    assert got["real"], got


# the kernels the default's match loads in a new process (numba's dispatchers holding code
# from its cache): each costs a new process 5 to 35 ms, by its code's size, and numba's
# set-up once. 23 for census + zncc + gradient-sad fused by fusion-learned, SGM and the
# five refiners, one signature each (one cache entry read per kernel)
MAX_KERNELS = 23


def test_the_default_match_loads_few_kernels():
    """Count the deferred kernels a default match binds and loads in a new process. A run
    that compiled a kernel (no cache yet) also compiled its callees: the count is taken
    again in a second process, which loads them all."""
    code = """
        import json, sys
        import numpy as np
        from fusionstereo import match
        from fusionstereo.matching import jit
        rng = np.random.default_rng(0)
        left = rng.random((40, 64, 3), dtype=np.float32)
        d = match(left, np.roll(left, -3, axis=1), disparities=(0, 7)).values
        # numba's typing and lowering tables (a module only they import): a compile's
        print(json.dumps(dict(jit.loaded_kernels(), tables="numba.typed.typedlist" in sys.modules)))
    """
    got = run_python(code)
    if got["compiled"]:
        got = run_python(code)
    assert got["compiled"] == 0 and got["tables"] is False
    assert 10 <= got["loaded"] <= MAX_KERNELS, got
    assert got["cache_loads"] == got["loaded"], got


def test_slic_after_its_background_warm_up_equals_slic_without():
    """SLIC's warm-up has OpenCV fill its CIELAB tables in a thread at a match's start;
    slic waits for it, and its labels are those of a process that never warmed up."""
    code = """
        import hashlib, json, sys, threading
        import numpy as np
        from fusionstereo.plugin.registry import get_registry
        seg = get_registry().create("segmenter", "slic", {"n_segments": 40})
        if WARM:
            seg.warm_up()
        rng = np.random.default_rng(3)
        image = np.kron(rng.random((6, 8, 3)), np.ones((8, 8, 1))).astype(np.float32)
        labels = seg.segment(image).labels
        print(json.dumps({"sha": hashlib.sha1(labels.tobytes()).hexdigest(),
                          "n": int(labels.max()) + 1,
                          "threads": sorted(t.name for t in threading.enumerate())}))
    """
    warm = run_python(code.replace("WARM", "True"))
    cold = run_python(code.replace("WARM", "False"))
    assert warm["sha"] == cold["sha"] and 30 <= warm["n"] <= 60, (warm["n"], cold["n"])
    assert "fusionstereo-lab" not in warm["threads"]          # done before slic converted


def test_kernels_load_from_the_cache_without_numbas_tables_and_compile_after_them(tmp_path):
    """A kernel read from numba's cache runs without numba's typing and lowering tables
    (their modules stay unimported) and without its bitcode parsed, its symbols read from
    its machine code (the same names as the bitcode's); a kernel compiled afterwards,
    calling it, has numba set the tables up first, links against the bitcode parsed then,
    and gives the right sums."""
    (tmp_path / "kern_c.py").write_text(textwrap.dedent("""
        import numpy as np
        from fusionstereo.matching.jit import njit

        @njit(cache=True)
        def twice(a):
            out = np.empty_like(a)
            for i in range(a.size):
                out[i] = 2.0 * a[i]
            return out
    """))
    (tmp_path / "kern_d.py").write_text(textwrap.dedent("""
        from fusionstereo.matching.jit import njit
        from kern_c import twice

        @njit(cache=True)
        def quadruple_sum(a):
            return twice(twice(a)).sum()
    """))
    code = """
        import json, sys
        import numpy as np
        import kern_c
        from fusionstereo.matching import jit
        from fusionstereo.matching import objsyms
        read, symbols = objsyms.defined_symbols, []
        objsyms.defined_symbols = lambda data: symbols.append(read(data)) or symbols[-1]
        a = np.arange(10.0)
        first = kern_c.twice(a).tolist()
        tables = "numba.typed.typedlist" in sys.modules   # imported by numba's tables alone
        stats = jit.loaded_kernels()
        out = {"first": first, "tables": tables, "loads": stats["cache_loads"]}
        library = next(iter(kern_c.twice.overloads.values())).library
        out["unparsed"] = "_pending_bitcode" in library.__dict__
        if not COMPILE and out["loads"]:     # the module for linking, parsed now: its symbols
            module = library._shared_module
            bitcode = {g.name for gs in (module.functions, module.global_variables)
                       for g in gs if not g.is_declaration}
            out["same_symbols"] = symbols == [bitcode]
        if COMPILE:
            import kern_d
            out["sum"] = kern_d.quadruple_sum(a)
            out["tables_after"] = "numba.typed.typedlist" in sys.modules
            out["compiled"] = jit.loaded_kernels()["compiled"]
        print(json.dumps(out))
    """
    run_python(code.replace("COMPILE", "False"), cwd=tmp_path)        # compiles twice, caches it
    loaded = run_python(code.replace("COMPILE", "False"), cwd=tmp_path)
    assert loaded["unparsed"] and loaded["same_symbols"], loaded
    got = run_python(code.replace("COMPILE", "True"), cwd=tmp_path)
    assert got["first"] == [2.0 * i for i in range(10)] and got["loads"] == 1
    assert got["tables"] is False and got["unparsed"]
    assert got["sum"] == 4.0 * 45 and got["compiled"] == 1 and got["tables_after"] is True


def test_a_one_shot_match_combines_the_confidence_only_for_an_output_asking_it(tmp_path, capsys):
    """``fusionstereo match`` without --confidence or --ply skips the confidence stage; the
    disparities are those of the match that combines it."""
    import numpy as np

    from fusionstereo.cli import main
    from fusionstereo.matching.io import read_pfm, write_image
    rng = np.random.default_rng(1)
    left = np.kron(rng.random((8, 12, 3)), np.ones((6, 6, 1))).astype(np.float32)
    write_image(tmp_path / "l.png", left)
    write_image(tmp_path / "r.png", np.roll(left, -4, axis=1))
    base = ["match", str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--disparities", "0:7",
            "--json"]
    stages = {}
    for name, extra in (("plain", []), ("asked", ["--confidence", str(tmp_path / "c.pfm")])):
        capsys.readouterr()
        assert main([*base, "--out", str(tmp_path / f"{name}.pfm"), *extra]) == 0
        stages[name] = json.loads(capsys.readouterr().out)["timings"]
    assert "confidence" not in stages["plain"] and "confidence" in stages["asked"]
    assert np.array_equal(read_pfm(tmp_path / "plain.pfm"), read_pfm(tmp_path / "asked.pfm"),
                          equal_nan=True)


def test_a_one_shot_match_from_the_shell_ends_with_its_output_whole(tmp_path):
    """Run as a command, a one-shot match ends without the interpreter's teardown: its JSON
    reaches a pipe whole, its map is written, an exit handler registered meanwhile does not
    run, and a failing match still exits 2 the usual way (in-process calls return: test_cli)."""
    import numpy as np

    from fusionstereo.matching.io import read_pfm, write_image
    rng = np.random.default_rng(1)
    left = np.kron(rng.random((8, 12, 3)), np.ones((6, 6, 1))).astype(np.float32)
    write_image(tmp_path / "l.png", left)
    write_image(tmp_path / "r.png", np.roll(left, -4, axis=1))
    code = """
        import atexit, sys
        from fusionstereo.cli import main
        atexit.register(lambda: print("TEARDOWN", file=sys.stderr))
        sys.argv = ["fusionstereo", *sys.argv[1:]]
        sys.exit(main())
    """
    base = [sys.executable, "-c", textwrap.dedent(code), "match", str(tmp_path / "l.png"),
            str(tmp_path / "r.png"), "--disparities", "0:7"]
    done = subprocess.run([*base, "--json", "--out", str(tmp_path / "d.pfm")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "TEARDOWN" not in done.stderr, done.stderr
    assert json.loads(done.stdout)["density"] > 0
    assert read_pfm(tmp_path / "d.pfm").shape == left.shape[:2]
    failed = subprocess.run([*base, "--set", "fuser.wieght=1"], capture_output=True, text=True)
    assert failed.returncode == 2 and "TEARDOWN" in failed.stderr
    assert failed.stderr.count("error:") == 1
