"""The plan store and the planner's logic import and work with no ROS package importable."""
import subprocess
import sys
import textwrap

#: Top-level packages of ROS 2 a ROS-free module must not need: rclpy, the message
#: packages the codec uses, and the runtime they sit on.
ROS_PACKAGES = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rcl_interfaces", "builtin_interfaces",
                "diagnostic_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_msgs", "trajectory_msgs",
                "visualization_msgs")


def run_blocked(body: str):
    code = textwrap.dedent(f"""
        import sys
        BLOCKED = {ROS_PACKAGES!r}
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in BLOCKED:
                    raise ImportError('blocked for this test: ' + name)
                return None
        sys.meta_path.insert(0, Block())
    """) + textwrap.dedent(body) + textwrap.dedent("""
        bad = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED)
        assert not bad, bad
        print('OK')
    """)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_the_block_refuses_a_ros_import():
    out = run_blocked("import bcbs_ros.ros.codec\n")
    assert out.returncode != 0 and "blocked for this test" in out.stderr


def test_plan_store_saves_and_loads_a_plan_without_ros(tmp_path):
    out = run_blocked(f"""
        import numpy as np
        from bcbs_ros.core.plan import FleetPlan
        from bcbs_ros.ros import plan_store
        plan = FleetPlan(10**9, ('uav1', 'uav2'), np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3), 60.0)
        path = {str(tmp_path / "state.json")!r}
        plan_store.save_plans(path, [plan_store.StoredPlan(plan, 312.5)])
        back = plan_store.load_fleet_plans(path, ('uav1', 'uav2', 'uav3'))
        assert back[0].plan.same_as(plan) and back[0].certified_min_separation_m == 312.5
        from bcbs_ros.core.errors import InvalidInputError
        try:
            plan_store.load_fleet_plans(path, ('uav1',))
            raise AssertionError('a file naming uav2 was loaded for a fleet of uav1 alone')
        except InvalidInputError as exc:
            assert "not in this planner's uav_ids ['uav1']: a file of another fleet or mission" in str(exc), exc
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("OK")


def test_the_planner_logic_imports_without_ros():
    out = run_blocked("""
        from bcbs_ros.fleet import (acceptance, answers, freshness, goals, history, planning, prediction, rejoin,
                                    repeats, requests, state)
        from bcbs_ros.core import plan, trigger
    """)
    assert out.returncode == 0, out.stderr


def test_the_solver_process_starts_and_solves_without_ros():
    out = run_blocked("""
        from bcbs_ros.core.scenario import load_scenario
        from bcbs_ros.fleet.solver_process import SolverProcess
        with SolverProcess(warm_up=False) as sp:
            assert sp.solve(load_scenario("case1")).success
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("OK")


def test_the_planner_parameters_take_the_optimizer_names_from_core_without_loading_scipy():
    """One list of optimizer names (core.options), and the planner process imports SciPy
    only in its worker: its parameter module must not pull SciPy in."""
    code = ("import sys; from bcbs_ros.ros import planner_params; from bcbs_ros.core import options; "
            "assert planner_params.OPTIMIZERS is options.OPTIMIZERS; "
            "assert not any(m == 'scipy' or m.startswith('scipy.') for m in sys.modules), 'scipy loaded'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
