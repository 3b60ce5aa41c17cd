"""bcbs_ros.sim (identification, autopilot, JSBSim wrapper, flight loop) works without ROS,
and imports jsbsim only when an aircraft is built; the core never imports either."""
import subprocess
import sys
import textwrap

import pytest


def run(code: str):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)


def test_sim_package_imports_without_rclpy_and_without_jsbsim_until_an_aircraft_is_built():
    out = run("""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in ('rclpy', 'jsbsim'):
                    raise ImportError('blocked for this test: ' + name)
                return None
        sys.meta_path.insert(0, Block())
        from bcbs_ros.sim import aircraft, autopilot, controls_log, flight, identify, j3cub_case
        ident = identify.Identification.load()
        assert ident.propeller.throttle_for(ident.propeller.thrust(0.5, 26.0), 26.0) > 0.49
        try:
            aircraft.Aircraft()
            raise AssertionError('an aircraft was built without jsbsim')
        except Exception as exc:
            assert "pip install 'bcbs_ros[jsbsim]'" in str(exc), exc
        assert not [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'jsbsim')]
        print('OK')
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "OK"


def test_the_core_imports_no_simulator():
    pytest.importorskip("jsbsim", reason="needs the jsbsim extra to show it is not imported")
    out = run("""
        import sys
        from bcbs_ros.core import scenario, solver
        solver.solve(scenario.load_scenario('j3cub_case1'))
        assert 'jsbsim' not in sys.modules and 'bcbs_ros.sim' not in sys.modules
        print('OK')
    """)
    assert out.returncode == 0, out.stderr
