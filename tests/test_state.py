"""The simulator's state layout: every slot of the 19-float state has exactly one name."""
from sitl import state


def test_slot_names_cover_the_state_once():
    slots = {name: v for name, v in vars(state).items() if name.startswith("I_")}
    assert sorted(slots.values()) == list(range(state.N_STATE))


def test_vector_slices_are_the_named_slots():
    x = list(range(state.N_STATE))
    assert x[state.POS] == [state.I_PN, state.I_PE, state.I_PD]
    assert x[state.VEL_BODY] == [state.I_U, state.I_V, state.I_W]
    assert x[state.QUAT] == [state.I_Q0, state.I_Q1, state.I_Q2, state.I_Q3]
    assert x[state.RATES] == [state.I_P, state.I_Q, state.I_R]
