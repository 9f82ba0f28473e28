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


def test_every_hil_frame_carries_the_next_sequence_number():
    sim = Simulator(seed=3)
    sim.start_in_trim(18.0)
    sim_link, ap = SimLink(), Autopilot()
    ap_link = HilLink(ap)
    seqs, answers = [], []
    for _ in range(12):  # BATTERY_STATUS and HIL_GPS frames join the stream on their schedules
        truth = sim.truth()
        data = sim_link.frames(truth, sim.sample_sensors(truth))
        seqs += [m.get_seq() for m in ap_link.mav.parse_buffer(data)]
        ap_link.receive(data)
        answers += [m.get_seq() for m in sim_link.mav.parse_buffer(ap_link.actuator_frame(ap.step(truth.time_s)))]
        sim.advance(0.02)
    assert seqs == [k % 256 for k in range(len(seqs))] and len(seqs) > 24
    assert answers == list(range(12))


def frame_at(sim_link, sim):
    truth = sim.truth()
    return sim_link.frames(truth, sim.sample_sensors(truth))


def test_a_restarted_simulator_continues_the_autopilots_clock_after_the_link_was_lost():
    ap = Autopilot()
    ap_link = HilLink(ap)
    first, first_link = Simulator(seed=1), SimLink()
    for _ in range(250):  # 5 s
        assert ap_link.receive(frame_at(first_link, first))
        ap_link.actuator_frame(ap.step(ap_link._t()))
        first.advance(0.02)
    t_before = ap.state.t
    second, second_link = Simulator(seed=2), SimLink()  # a new process: its time starts at 0
    assert not ap_link.receive(frame_at(second_link, second))  # while the link is up: stale, refused
    assert ap_link.bad_frames == 1 and ap.state.t == t_before
    ap_link.new_timeline()  # the process saw the link lost
    assert ap_link.receive(frame_at(second_link, second)) and ap_link.restarted and ap_link.restarts == 1
    assert abs(ap.state.t - (t_before + 0.02)) < 1e-9
    (cmd,) = second_link.receive(ap_link.actuator_frame(ap.step(ap_link._t())))
    assert cmd.time_usec == 0  # the echo is in the simulator's own time
    second.advance(0.02)
    assert ap_link.receive(frame_at(second_link, second)) and not ap_link.restarted
    assert abs(ap.state.t - (t_before + 0.04)) < 1e-9
    # a simulator that was only paused goes on in its own time: no offset
    ap_link.new_timeline()
    second.advance(1.0)
    assert ap_link.receive(frame_at(second_link, second)) and not ap_link.restarted
    assert abs(ap.state.t - (t_before + 1.04)) < 1e-9
