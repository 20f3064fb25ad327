"""The ExecuteMission result in both directions: the node fills it from the core's result,
the main job reads it back into the same result (and the same summary fields as offline)."""
from auv_interfaces.action import ExecuteMission

from auv_mission_manager.conversions import fill_result, result_info
from auv_mission_manager.core.state_machine import MissionResultInfo


def test_result_read_back_from_the_action_result_is_the_core_result(graph):
    res = MissionResultInfo(success=True, reason="reached destination 5", final_route=(1, 2, 3, 5),
                            tasks_done=(12, 35), priority_collected=8.0, elapsed_time=320.5,
                            remaining_time=79.5, route_calls=2, path_calls=5, replans=1, cut_short=(3,))
    back = result_info(fill_result(ExecuteMission.Result(), res, graph))
    assert back == res
    s = back.summary()
    assert s["tasks_done"] == [12, 35] and s["n_tasks"] == 2 and s["cut_short"] == [3]
    assert s["priority"] == 8.0 and s["remaining_time"] == 79.5 and s["success"] is True
