"""Heavy calls release the GIL: another Python thread runs while `simulate` integrates."""

import threading
import time

import axlediag


def test_a_second_thread_makes_progress_during_a_long_simulate():
    ticks = []
    running = threading.Event()
    running.set()

    def count():
        while running.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    started = time.perf_counter()
    t.start()
    try:
        # About a second of integration (400 000 RK4 steps and the Lyapunov run beside them).
        axlediag.simulate(speed_rpm=2304, torque_nm=153, duration_s=2.0, decimate=100)
    finally:
        ended = time.perf_counter()
        running.clear()
        t.join()
    during = [x for x in ticks if started + 0.05 < x < ended - 0.05]
    elapsed = ended - started
    assert elapsed > 0.3, f"simulate took {elapsed:.3f} s, too short to tell"
    # Held GIL: the thread would tick at most a few times (the interpreter's 5 ms switch
    # interval does not apply while Rust holds it). Released: ~1 tick per ms.
    assert len(during) > 0.2 * (elapsed - 0.1) * 1000, f"{len(during)} ticks in {elapsed:.3f} s"
