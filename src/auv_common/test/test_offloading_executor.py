"""OffloadingExecutor (auv_common.node_main): the callbacks of the offloaded groups and the
entity-less tasks run on its pool, everything else on the spin thread, which keeps taking
messages while an offloaded callback blocks (ROS_DOMAIN_ID 22, a private context)."""
from __future__ import annotations

import contextlib
import threading
import time

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.task import Future
from std_msgs.msg import Int32
from std_srvs.srv import Trigger

from auv_common.node_main import OffloadingExecutor

DOMAIN = 22


def wait_for(cond, timeout: float = 10.0) -> bool:
    t_end = time.monotonic() + timeout
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.01)   # the executor thread does the work; this only polls
    return cond()


@contextlib.contextmanager
def spinning(**kw):
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node("offload_test", context=ctx)
    group = MutuallyExclusiveCallbackGroup()
    ex = OffloadingExecutor([group], context=ctx, **kw)
    ex.add_node(node)
    errors: list[BaseException] = []

    def spin():
        try:
            ex.spin()
        except Exception as exc:  # noqa: BLE001 - recorded for the test
            errors.append(exc)

    t = threading.Thread(target=spin, daemon=True)
    t.start()
    try:
        yield node, group, ex, errors
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        t.join(5.0)


def test_subscriptions_run_on_the_spin_thread_while_an_offloaded_service_blocks():
    with spinning() as (node, group, ex, _):
        release, inside = threading.Event(), threading.Event()
        threads: dict[str, str] = {}
        got: list[int] = []

        def slow(req, resp):
            threads["service"] = threading.current_thread().name
            inside.set()
            release.wait(10.0)
            resp.success = True
            return resp

        def on_msg(msg):
            threads["subscription"] = threading.current_thread().name
            got.append(msg.data)

        node.create_service(Trigger, "slow", slow, callback_group=group)
        node.create_subscription(Int32, "numbers", on_msg, 10)
        pub = node.create_publisher(Int32, "numbers", 10)
        cli = node.create_client(Trigger, "slow")
        assert cli.wait_for_service(timeout_sec=10.0)
        fut = cli.call_async(Trigger.Request())
        assert inside.wait(10.0), "the service callback never started"
        for i in range(5):
            pub.publish(Int32(data=i))
        assert wait_for(lambda: len(got) == 5), f"only {got} arrived while the service blocked"
        assert not fut.done()
        release.set()
        assert wait_for(fut.done) and fut.result().success
        assert threads["service"].startswith("offloaded")
        assert threads["subscription"] == threading.main_thread().name or \
            not threads["subscription"].startswith("offloaded")


def test_entity_less_tasks_run_on_the_pool_only_when_asked():
    for tasks in (False, True):
        with spinning(tasks=tasks) as (node, _, ex, _e):
            where = []
            ex.create_task(lambda: where.append(threading.current_thread().name))
            ex.wake()
            assert wait_for(lambda: where)
            assert where[0].startswith("offloaded") is tasks


def test_a_suspended_coroutine_task_on_the_pool_is_resumed():
    with spinning(tasks=True) as (node, _, ex, _e):
        later, steps = Future(), []

        async def coro():
            steps.append("before")
            steps.append(await later)

        task = ex.create_task(coro)
        ex.wake()
        assert wait_for(lambda: steps == ["before"])
        later.set_result("after")
        ex.wake()
        assert wait_for(task.done) and steps == ["before", "after"]


def test_an_exception_in_an_offloaded_callback_reaches_spin():
    with spinning() as (node, group, ex, errors):
        node.create_timer(0.01, lambda: 1 / 0, callback_group=group)
        assert wait_for(lambda: errors), "spin did not raise"
        assert isinstance(errors[0], ZeroDivisionError)
