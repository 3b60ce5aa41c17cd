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
