"""The HIL link's lockstep contract, end to end in bytes: each frame is answered once and steps the
autopilot once; the simulator's resend of an unanswered frame gets the same answer again, with no
second control step (which would be a dt=0 step: integrators and filters fed twice)."""
from autopilot.hil import HilLink
from autopilot.vehicle import Autopilot
from sitl.hil import SimLink
from sitl.simulator import Simulator


def test_a_resent_frame_is_answered_again_without_a_second_control_step():
    sim = Simulator(seed=3)
    sim.start_in_trim(18.0)
    ap = Autopilot()
    ap_link, sim_link = HilLink(ap), SimLink()
    truth = sim.truth()
    frame = sim_link.frames(truth, sim.sample_sensors(truth))
    assert ap_link.receive(frame) and not ap_link.repeated
    answer = ap_link.actuator_frame(ap.step(ap_link._t()))
    steps_t = ap._last_t
    # the answer was lost: the simulator sends the very same frame again
    assert not ap_link.receive(frame)
    assert ap_link.repeated and ap_link.repeats == 1 and ap_link.bad_frames == 0
    assert ap_link.last_answer == answer and ap._last_t == steps_t
    (cmd,) = sim_link.receive(ap_link.last_answer)
    assert cmd.time_usec == round(truth.time_s * 1e6)
    # the next frame is new again; an older one is stale and counted as bad
    sim.advance(0.02)
    truth2 = sim.truth()
    assert ap_link.receive(sim_link.frames(truth2, sim.sample_sensors(truth2))) and not ap_link.repeated
    assert not ap_link.receive(frame) and not ap_link.repeated and ap_link.bad_frames == 1
