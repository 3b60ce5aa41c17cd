"""The numerical core imports and solves without ROS and without matplotlib."""
import subprocess
import sys
import textwrap


def test_core_imports_and_solves_with_rclpy_and_matplotlib_unimportable():
    code = textwrap.dedent("""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in ('rclpy', 'matplotlib', 'rosidl_runtime_py'):
                    raise ImportError('blocked for this test: ' + name)
                return None
        sys.meta_path.insert(0, Block())
        import bcbs_ros.core
        from bcbs_ros.core import bernstein, boundary, dynamics, guess, nlp, problem, result
        from bcbs_ros.core import scenario, solver, trajectory, verify
        r = solver.solve(scenario.load_scenario('case1'))
        assert r.success, r.message
        bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'matplotlib')]
        assert not bad, bad
        print('OK', round(r.T_s, 3))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("OK")


def test_core_modules_import_numpy_and_scipy_only_and_scenario_adds_pyyaml():
    # The design card: the numerical core depends on numpy and scipy; reading scenario
    # files (bcbs_ros.core.scenario) is the one place that also needs PyYAML.
    code = textwrap.dedent("""
        import sys
        def third_party():
            # Private top-level names (_moduleTNC, _cython_3_2_4 ...) are compiled parts of
            # numpy and scipy, not packages of their own.
            names = {m.split('.')[0] for m in sys.modules if not m.startswith('_')}
            return names - set(sys.stdlib_module_names) - {'bcbs_ros', 'cython_runtime'}
        before = third_party()
        from bcbs_ros.core import bernstein, boundary, dynamics, errors, grids, guess, interior, loiter, nlp
        from bcbs_ros.core import problem, result, solver, trajectory, vehicle, verify
        core = third_party() - before
        from bcbs_ros.core import scenario
        print(sorted(core), sorted(third_party() - before - core))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    core, scenario = (eval(part + "]") for part in out.stdout.strip()[:-1].split("] "))
    assert set(core) <= {"numpy", "scipy"} and {"numpy", "scipy"} <= set(core), out.stdout
    assert scenario == ["yaml"], out.stdout
