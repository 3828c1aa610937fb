"""Run-time parameter changes, through each node's ``set_parameters`` service (rcl_interfaces/srv/SetParameters)
on real node processes: a value out of range, of a wrong choice or for a start-up-only parameter is refused
with the reason and changes nothing; a good value is applied."""

from __future__ import annotations

import pytest
from ca3p_msgs_py.testing import spin_until

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")


class ParamClient:
    """Calls ``/<node>/set_parameters`` and ``/<node>/get_parameters`` from a node of its own context."""

    def __init__(self, node_name: str):
        from rcl_interfaces.srv import GetParameters, SetParameters
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("test_param_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.set_cli = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.get_cli = self.node.create_client(GetParameters, f"/{node_name}/get_parameters")
        assert self.set_cli.wait_for_service(timeout_sec=60.0) and self.get_cli.wait_for_service(timeout_sec=10.0)

    def _call(self, cli, request):
        future = cli.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=30.0)
        assert future.done(), "no answer from the node"
        return future.result()

    def set(self, **values) -> list:
        """One SetParameters call (each parameter set on its own); the results in order."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        return list(self._call(self.set_cli, request).results)

    def get(self, *names):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        answer = self._call(self.get_cli, GetParameters.Request(names=list(names)))
        return [parameter_value_to_python(v) for v in answer.values]

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _refused(client: ParamClient, words: str, **value):
    (name, v), = value.items()
    before = client.get(name)
    (result,) = client.set(**value)
    assert not result.successful and words in result.reason, (value, result.reason)
    assert client.get(name) == before, f"{name} changed although refused"


def _applied(client: ParamClient, proc, **values):
    results = client.set(**values)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert client.get(*values) == list(values.values())
    assert proc.wait_for_output("parameters changed", 20.0), proc.log_text()[-3000:]


def test_perception_refuses_a_gain_out_of_range_and_an_unknown_world_frame_source(processes):
    proc = processes.start("ca3p-perception-node", name="perception", ros_args=["-p", "scene_file:=paper_scene0"])
    client = ParamClient("ca3p_perception")
    try:
        _refused(client, "filter_alpha", filter_alpha=7.0)
        _refused(client, "'bogus' is not one of tabletop, reference", world_frame_source="bogus")
        _refused(client, "read-only", scene_file="paper_scene1")
        _refused(client, "type", filter_alpha=1)  # an int for a float
        _applied(client, proc, filter_alpha=0.5, world_frame_source="reference")
        assert proc.poll() is None, proc.log_text()[-3000:]
    finally:
        client.close()


def test_sim_refuses_a_negative_camera_rate_and_applies_a_good_one(processes):
    from ca3p_msgs_py.ros.qos import qos_for
    from sensor_msgs.msg import Image

    from ca3p_msgs_py import names

    proc = processes.start("ca3p-sim-node", name="sim", ros_args=[
        "-p", "scene_file:=paper_scene0", "-p", "renderer:=tiny", "-p", "camera_rate:=0.0",
        "-p", "camera_width:=160", "-p", "camera_height:=120", "-p", "markers_rate:=0.0"])
    client = ParamClient("ca3p_sim")
    try:
        images = []
        client.node.create_subscription(Image, names.CAMERA_IMAGE, images.append, qos_for(names.CAMERA_IMAGE))
        _refused(client, "camera_rate", camera_rate=-3.0)
        _refused(client, "read-only", physics_rate=480.0)
        _applied(client, proc, camera_rate=5.0)
        assert spin_until(client.executor, lambda: len(images) >= 2, 60.0), proc.log_text()[-3000:]
        assert (images[-1].width, images[-1].height) == (160, 120)
    finally:
        client.close()


def test_controller_refuses_out_of_range_limits_and_applies_good_ones(processes):
    proc = processes.start("ca3p-controller-node", name="controller", ros_args=["-p", "scene_file:=paper_scene0"])
    client = ParamClient("ca3p_controller")
    try:
        _refused(client, "max_replans", max_replans=1000)
        _refused(client, "push_speed", push_speed=-0.05)
        _refused(client, "read-only", control_rate=50.0)
        _applied(client, proc, max_replans=3, push_speed=0.04, clear_view=False)
    finally:
        client.close()


def test_planner_refuses_an_unknown_planner_and_a_negative_time_limit(processes):
    proc = processes.start("ca3p-planner-node", name="planner", ros_args=["-p", "scene_file:=paper_scene0"])
    assert proc.wait_for_output("planner_node ready", 60.0), proc.log_text()[-3000:]
    client = ParamClient("ca3p_planner")
    try:
        _refused(client, "'bogus' is not one of ca3p, ca3p-s, rrtc", planner="bogus")
        _refused(client, "time_limit", time_limit=-1.0)
        _refused(client, "read-only", scene_file="paper_scene1")
        _applied(client, proc, planner="rrtc", seed=4)
    finally:
        client.close()


def test_one_wildcard_parameter_file_sets_the_scene_of_every_node(processes, tmp_path):
    shared = tmp_path / "all.yaml"
    shared.write_text("/**:\n  ros__parameters:\n    scene_file: paper_scene2\n")
    started = {exe: processes.start(exe, name=exe, ros_args=["--params-file", str(shared)])
               for exe in ("ca3p-perception-node", "ca3p-controller-node", "ca3p-sim-node")}
    for exe, proc in started.items():
        assert proc.wait_for_output("paper_scene2", 60.0), (exe, proc.log_text()[-3000:])
