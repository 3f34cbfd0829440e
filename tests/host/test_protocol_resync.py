"""The host's reply parser finds every intact reply whatever noise surrounds it, and never invents one."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from plazer import protocol as P

# A window of frames in flight: (cmd, words, tag); their replies as the bridge sends them.
WINDOW = [(P.Cmd.WRITE_FIXED, 8, 1), (P.Cmd.READ, 3, 2), (P.Cmd.WRITE, 1, 3), (P.Cmd.STATUS, 1, 4)]


def reply(cmd: int, words: int, tag: int) -> bytes:
    if cmd == P.Cmd.READ:
        return P.encode_response(P.Status.OK, tag, words - 1, [0x5A5A5A5A, 0xA5, tag][:words])
    if cmd == P.Cmd.STATUS:
        return P.encode_response(P.Status.OK, tag, P.STATUS_WORDS - 1, [P.BRIDGE_MAGIC, 0x0003FF01, 9, 0])
    return P.encode_response(P.Status.OK, tag, words - 1)


def parse_all(stream: bytes) -> list[P.Response]:
    """Everything the parser accepts from ``stream`` for the window, fed in small chunks."""
    parser = P.ResponseParser()
    expected = {t: (c, w) for c, w, t in WINDOW}
    got: list[P.Response] = []
    pos = 0
    while True:
        r = parser.next_for({t: e for t, e in expected.items() if t not in {g.tag for g in got}})
        if r is not None:
            got.append(r)
            continue
        if pos < len(stream):
            parser.feed(stream[pos:pos + 5])
            pos += 5
        elif not parser.drop_sync():  # the end: what is left is a cut reply or noise
            return got


noise = st.binary(max_size=12).map(lambda b: b.replace(b"\x5a", b"\x5a\x00"))  # plenty of false SYNCs


@settings(max_examples=300, deadline=None)
@given(gaps=st.lists(noise, min_size=len(WINDOW) + 1, max_size=len(WINDOW) + 1),
       cut=st.lists(st.booleans(), min_size=len(WINDOW), max_size=len(WINDOW)))
def test_intact_replies_are_found_in_order_through_noise_and_cuts(gaps: list[bytes], cut: list[bool]) -> None:
    stream = bytearray(gaps[0])
    intact = []
    for (cmd, words, tag), g, c in zip(WINDOW, gaps[1:], cut):
        r = reply(cmd, words, tag)
        if c:
            stream += r[:len(r) // 2]  # a reply cut short (a lost byte run)
        else:
            stream += r
            intact.append(tag)
        stream += g
    got = parse_all(bytes(stream))
    assert [r.tag for r in got] == intact
    assert all(r.status == P.Status.OK for r in got)
    read = next((r for r in got if r.tag == 2), None)
    if read is not None:
        assert read.data == [0x5A5A5A5A, 0xA5, 2]


def test_one_stray_sync_before_a_write_reply() -> None:
    """The case that used to fail a write that had run: 0x5A, then the reply."""
    parser = P.ResponseParser()
    parser.feed(b"\x5a" + reply(P.Cmd.WRITE, 1, 7))
    r = parser.next(P.Cmd.WRITE, 1)
    assert r is not None and r.tag == 7 and parser.resyncs == 1
