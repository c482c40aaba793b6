"""Encodings: round trips and total decoders."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from snp_host.service import codec, keys


def test_mass_batch_round_trip_and_layout():
    samples = [(5_000_000 + 12_500 * i, 10.0 + 0.25 * i) for i in range(4)]
    body = codec.encode_mass_batch(samples, seq=7)
    assert len(body) == 18 + 8 * 4 and body[:3] == b"SM\x01"
    b = codec.decode_mass_batch(body)
    assert b.seq == 7 and b.t0_us == 5_000_000 and list(b.samples) == samples and not b.gap


@settings(deadline=None)
@given(st.binary(max_size=200))
def test_decoders_are_total(data):
    for decode in (codec.decode_mass_batch, codec.decode_event):
        try:
            decode(data)
        except codec.CodecError:
            pass


def test_event_schema_is_checked():
    body = codec.encode_event("phase", "s1", {"phase": "lift"}, seq=3)
    ev = codec.decode_event(body, "phase")
    assert (ev.kind, ev.station, ev.seq, ev.data) == ("phase", "s1", 3, {"phase": "lift"})
    with pytest.raises(codec.CodecError, match="expected a 'plan'"):
        codec.decode_event(body, "plan")
    with pytest.raises(codec.CodecError, match="schema"):
        codec.decode_event(body.replace(b'"schema":1', b'"schema":2'))


def test_out_of_order_samples_are_refused():
    with pytest.raises(codec.CodecError):
        codec.encode_mass_batch([(10, 1.0), (5, 1.0)], 0)


@pytest.mark.parametrize("bad", ["", "a/b", "*", "s 1", "x" * 64, "$s"])
def test_station_ids_are_one_plain_chunk(bad):
    with pytest.raises(ValueError):
        keys.check_station_id(bad)


_json = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() |
                     st.text(max_size=10),
                     lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c,
                                                                          max_size=3),
                     max_leaves=8)


@settings(deadline=None)
@given(st.dictionaries(st.sampled_from(["target_g", "aperture_mm", "method", "material", "x"]),
                       _json | st.floats(0, 80) | st.sampled_from(["closed_loop", "snp"]), max_size=5))
def test_pick_validation_is_total_and_only_passes_in_range_known_values(args):
    from snp_host.service.commands import CommandLimits, CommandRefused, validate_pick

    limits = CommandLimits(0.5, 60.0, ("staples",), ("snp", "gi", "closed_loop"), (), "staples",
                           aperture_min_mm=10.0, aperture_max_mm=71.12)
    try:
        cmd = validate_pick(args, limits)
    except CommandRefused as exc:
        assert exc.code in ("bad_request", "out_of_range", "unknown_method", "unknown_material")
        return
    # exactly one of a target mass and an aperture, each inside the station's limits
    assert (cmd.target_g is None) != (cmd.aperture_mm is None)
    if cmd.target_g is not None:
        assert 0.5 <= cmd.target_g <= 60.0 and "aperture_mm" not in args
    else:
        assert 10.0 <= cmd.aperture_mm <= 71.12 and cmd.method != "closed_loop"
    assert cmd.method in ("snp", "gi", "closed_loop") and cmd.material == "staples"


def test_a_pick_by_aperture_is_checked_like_a_target():
    from snp_host.service.commands import CommandLimits, CommandRefused, validate_pick

    limits = CommandLimits(0.5, 60.0, ("staples",), ("snp", "closed_loop"), (), "staples",
                           aperture_min_mm=10.0, aperture_max_mm=71.12)
    assert validate_pick({"aperture_mm": 40}, limits).aperture_mm == 40.0
    for args, code in [({}, "bad_request"), ({"target_g": 5, "aperture_mm": 40}, "bad_request"),
                       ({"aperture_mm": 80}, "out_of_range"), ({"aperture_mm": -1}, "out_of_range"),
                       ({"aperture_mm": "40"}, "bad_request"),
                       ({"aperture_mm": 40, "method": "closed_loop"}, "bad_request")]:
        with pytest.raises(CommandRefused) as exc:
            validate_pick(args, limits)
        assert exc.value.code == code, args
