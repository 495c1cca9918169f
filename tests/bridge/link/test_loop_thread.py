import asyncio
import threading
import time

import pytest

from gasswarm.bridge.link.loop_thread import LoopError, LoopThread


@pytest.fixture
def loop():
    messages = []
    lt = LoopThread("t", log=messages.append)
    lt.messages = messages
    yield lt
    lt.close()


def test_call_runs_on_the_loop_thread_and_returns_or_raises(loop):
    assert loop.call(lambda: threading.current_thread().name) == "t-loop"
    with pytest.raises(ZeroDivisionError):
        loop.call(lambda: 1 / 0)


def test_run_waits_for_a_coroutine(loop):
    async def later(x):
        await asyncio.sleep(0.01)
        return x * 2

    assert loop.run(later(21)) == 42


def test_a_failing_callback_is_logged_and_the_loop_goes_on(loop):
    def boom():
        raise ValueError("bad value")

    loop.call_soon(boom)
    assert loop.call(lambda: "alive") == "alive"
    assert any("ValueError: bad value" in m for m in loop.messages)


def test_a_wedged_loop_is_reported_not_waited_for(loop):
    loop.call_soon(time.sleep, 0.5)  # a callback that blocks: what callbacks must not do
    with pytest.raises(LoopError, match="did not answer within 0.1 s"):
        loop.call(lambda: None, timeout_s=0.1)


def test_run_from_the_loop_itself_and_after_close_are_errors(loop):
    async def inner():
        return 1

    with pytest.raises(LoopError, match="own thread"):
        loop.call(lambda: loop.run(inner()))
    loop.close()
    with pytest.raises(LoopError, match="closed"):
        loop.run(inner())
    loop.call_soon(print)  # dropped, no error


def test_call_later_and_readers_on_the_loop(loop):
    import socket

    a, b = socket.socketpair()
    got = []
    done = threading.Event()

    def readable():
        got.append(a.recv(100))
        done.set()

    loop.call(loop.add_reader, a.fileno(), readable)
    loop.call(loop.call_later, 0.02, b.send, b"hello")
    assert done.wait(2.0) and got == [b"hello"]
    loop.call(loop.remove_reader, a.fileno())
    a.close()
    loop.call(loop.remove_reader, -1)  # a closed socket's fd: no error
    b.close()
