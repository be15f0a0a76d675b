"""SCIP 2.0 codec and deframers: golden bytes from SCIP 2.0 (C-42-03320B) and real UXM-30LX-E captures."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols import scip
from estimator.protocols.scip import (
    CommandDeframer,
    GdCommand,
    MdCommand,
    MeCommand,
    ReplyDeframer,
    ScanReply,
    ScipReply,
)

# --- literal copies of the real UXM-30LX-E capture (host wrote VV, PP, II, TM0, TM1 x10, TM2, BM, CR00, GD)
UXM_VV_REPLY = (
    b"VV\n00P\n"
    b"VEND:Hokuyo Automatic Co.,Ltd.;[\n"
    b"PROD:SOKUIKI Sensor Tough-URG UXM-30LX-E;Z\n"
    b"FIRM:0.3.01(11/Mar./2010);Z\n"
    b"PROT:SCIP 2.0;N\n"
    b"SERI:H0909106;N\n\n"
)
UXM_PP_REPLY = (
    b"PP\n00P\n"
    b"MODL:UXM-30LX-E(Hokuyo Automatic Co.,Ltd.);K\n"
    b"DMIN:100;c\n"
    b"DMAX:100000;5\n"
    b"ARES:1440;^\n"
    b"AMIN:0;?\n"
    b"AMAX:760;n\n"
    b"AFRT:380;2\n"
    b"SCAN:1200;R\n\n"
)
UXM_II_REPLY = (
    b"II\n00P\n"
    b"MODL:UXM-30LX-E(Hokuyo Automatic Co.,Ltd.);K\n"
    b"LASR:ON;9\n"
    b"SCSP:Initial(1200[rpm]);H\n"
    b"MESM:STANDARD(max:100000[mm]);1\n"
    b"SBPS:USB Full Speed;P\n"
    b"TIME:323D56;`\n"
    b"STAT:Sensor works well.;8\n\n"
)
UXM_TM1_STAMPS = [b"<SfkP", b"<SflQ", b"<SfmR", b"<SfnS", b"<SfoT", b"<SfoT", b"<Sg0V", b"<Sg1W", b"<Sg2X",
                  b"<Sg3Y"]
UXM_CR_REPLY = b"CR00\n04T\n\n"
UTM_BM_REPLY = b"BM\n02R\n\n"
UTM_ME_ACK = b"ME0000108001101\n00P\n\n"
UXM_GD_REPLY_LINES = [
    b'GD0000076001',
    b'00P',
    b'<SoaO',
    b'05Q05Q09<0DO0Do0Do0E=0E=0Dm0Dk0Dd0Dd0E20E40E=0EA0EA0E[0E_0E_0EE0n',
    b'E@0E<0E<0E10E10E60E80EH0F60F90F90F90Em0E:0E:0Eh0F60F60F70F90F;0Fi',
    b'A0FA0FA0F:0F:0F60F=0F=0F=0F=0F=0FB0F=0FA0FA0FA0FH0FL0FL0FK0FK0FPD',
    b'0FP0FM0FK0FH0FE0FD0F20E>0Dn0Di0Dk0Dj0Dj0Dj0Dk0Dn0Do0E60E<0E<0E;0Q',
    b'E;0FF0FY0FY0FZ0F\\0F^0F_0Fa0Fg0Fj0Fj0Fi0Fi0Fo0Fo0Fo0Fo0G20G40G90GV',
    b':0G:0G90G90G=0G?0GC0GD0GM0GK0GN0GN0GP0GT0GT0GN0GN0GX0GX0GW0GW0GZ\\',
    b'0Gg0Gg0Go0Go0H60H60H<0H@0HF0HO0HP0HP0HY0H\\0Hb0Hb0Hj0Hn0I30I80I>0:',
    b'I@0I@0IG0IO0IO0IO0IO0IT0IZ0I[0I`0Id0If0Ig0In0Io0J40JP0J]0J`0Je0JL',
    b'f0Jm0K70K=0K=0KG0KK0KT0K[0Kk0Kl0L50L?0LF0LP0LT0Ld0Ld0M70M=0M?0MEO',
    b'0M]0Ma0Mi0N00N:0N:0Mn0Mn0Mk0MT0MT0Me0OV0Z?0_E0_a0_a0_W0_K0_?0_50B',
    b'^n0^c0^W0^N0^@0^60^30]k0]\\0]O0]M0]E0]<0\\[0\\R0\\J0\\D0\\>0\\:0\\20[k0[m',
    b'`0[X0[H0[F0[<0Zl0Zh0Z]0Z]0ZS0ZE0Z?0Z70Yg0Yg0Yk0ZN0ZN0ZP0ZM0ZI0Z9U',
    b'0Z60Yl0Yg0Yd0Y_0YQ0YM0YH0Y>0Y>0Y:0Xl0Xl0Xf0Xa0XZ0XU0X30Wo0Wj0We08',
    b'Wb0W`0W^0W^0WX0WT0WR0WN0WI0WD0WC0W60W00Vj0Vj0Vh0Vf0V\\0V\\0VT0VP0VO',
    b'N0VH0VF0VB0V>0V<0V40Uo0Um0Ul0Uh0Uh0Ua0U[0UZ0UU0UQ0UL0UK0UJ0UI0UFo',
    b'0UD0UD0U>0U:0U:0U:0U20U20U20U00U00U00Th0Tf0Tb0TZ0TZ0TZ0T\\0TZ0TX0f',
    b'TT0TT0TX0TX0TT0TR0TP0TO0TN0TK0TL0TK0T90S>0S<0S<0S90S90S90S40S40S^',
    b'60S60S50S40S40S30S30S20Ro0S20S20S20S20S20S20S30S30S40S30S30S30S3P',
    b'0S30S20S20S20S50S60S60S20S20S50S60S60S60S70S70S90S70S;0S;0S=0S=0R',
    b'S=0SE0SY0SE0S@0S@0SB0Se0Se0Se0Se0Si0Sk0Sk0So0T10T10T10T30T30T50T[',
    b'G0Tc0Tc0Tb0T`0T`0T`0Ta0Tb0Td0Ti0Tj0Tk0Tk0Tk0U10U60U80U:0U;0U;0U>b',
    b'0UF0UF0UF0UJ0UL0UN0UY0U[0U^0Ui0Uj0Uk0Um0V30V=0VA0VE0VH0VP0VS0V[0@',
    b'Vh0Vi0W70W70WC0WM0WO0WT0WW0W[0Wd0Wl0X40X<0XV0X\\0X`0Xj0Y40Y60Y;0Yk',
    b'@0YE0YM0YP0YX0Y[0Ye0Yi0Z20Z>0ZE0ZG0ZH0ZW0ZX0Z^0Zl0[00[80[=0[J0[Sb',
    b'0[^0[b0[o0\\70\\@0\\B0\\I0\\R0\\S0\\R0\\Q0\\C0\\=0\\=0\\G0\\X0]C0]i0^l0_c0`f0Z',
    b'a[0a[0<[0<W0<W0<Z0<Z0<T0<T0<F0<F0<B0<>0<>0<>0<40;n0;m0;m0;h0;f0;9',
    b'd0;^0;]0;]0;]0;X0;X0;U0;R0;Q0;K0;I0;F0;C0;C0;B0;>0;:0;:0;70;30:nc',
    b'0:b0:b0:d0:e0:e0:\\0:W0:R0:P0:O0:O0:O0:M0:I0:I0:;0::0::0:;0:;0:10;',
    b':10:50:50:009n09f09e09e09h09l09m09m09k09c09b09b09^09^09_09_09R09?',
    b'O09N09N09N09L09F09L09F09F09F09D09D09D09D09>09>09>096096096096090H',
    b'08o08o08o08i08i08i08m08m08m08i08h08h08`08`08a08a08Z08Z08Z08Z08Y03',
    b'8U08U08V08\\08V08Z08V08T08R08P08P08S08S08O08K08O08M08M08K08J08E08[',
    b'D08D08E08N08N08L08L08L08A08A08A08B08B08C08G08G08D08A08?08?08?08Cb',
    b'08C08;08;08;08908908908908608308108108007k07^07>06l06j06g06c06_04',
    b'6^06Q06N06H06H06N06\\06l07907?07P07e07j07m07l08008508;08<08<084088',
    b'408508508208007d07I05e05A05A06]07507506R06C=',
]
UXM_GD_REPLY = b"\n".join(UXM_GD_REPLY_LINES) + b"\n\n"
UXM_II_TIME_BEFORE_GD = 0x323FAA
"""II answered ``TIME:323FAA;9`` just before the GD."""


def _feed_all(deframer, data: bytes, size: int) -> list:
    out = []
    for i in range(0, len(data), size):
        out += deframer.feed(data[i : i + size])
    return out


# --- checksum and character encoding (SCIP.md examples) ---
@pytest.mark.parametrize(("status", "line"), [("00", b"00P"), ("99", b"99b"), ("0E", b"0Ee"), ("04", b"04T")])
def test_status_line_checksum(status, line):
    assert scip.encode_status(status) == line
    assert scip.strip_checksum(line) == status.encode()


def test_kv_checksum_covers_key_and_value_only():
    assert scip.encode_kv_line("DMIN", "100") == b"DMIN:100;c"
    assert scip.encode_kv_line("TIME", "323D56") == b"TIME:323D56;`"
    assert scip.encode_kv_line("MODL", "UXM-30LX-E(Hokuyo Automatic Co.,Ltd.)") == (
        b"MODL:UXM-30LX-E(Hokuyo Automatic Co.,Ltd.);K")
    with pytest.raises(scip.ScipChecksumError):
        scip.decode_kv_line(b"DMIN:101;c")


@pytest.mark.parametrize(("value", "chars"), [(1234, b"CB"), (5432, b"1Dh"), (16000000, b"m2@0")])
def test_spec_encodings(value, chars):
    assert scip.encode_int(value, len(chars)) == chars
    assert scip.decode_int(chars) == value
    assert scip.encode_values([value, value], len(chars)) == chars * 2
    assert scip.decode_values(chars * 3, len(chars)).tolist() == [value] * 3


def test_encoding_limits():
    with pytest.raises(ConfigError, match=r"0\.\.262143"):
        scip.encode_int(1 << 18, 3)
    with pytest.raises(ConfigError):
        scip.encode_values(np.array([5, -1]), 3)
    with pytest.raises(ProtocolError):
        scip.decode_values(b"0\x7f0", 3)
    with pytest.raises(ProtocolError):
        scip.decode_values(b"0000", 3)
    with pytest.raises(ConfigError):
        scip.encode_int(1, 5)


def test_vectorised_matches_scalar():
    rng = np.random.default_rng(5)
    values = rng.integers(0, 1 << 18, size=761)
    joined = b"".join(scip.encode_int(v, 3) for v in values)
    assert scip.encode_values(values, 3) == joined
    assert np.array_equal(scip.decode_values(joined, 3), values)


# --- commands ---
@pytest.mark.parametrize(("command", "line"), [
    (MdCommand(0, 760, 1, 0, 0), b"MD0000076001000\n"),
    (GdCommand(0, 760, 1), b"GD0000076001\n"),  # the capture
    (MeCommand(0, 1080, 1, 1, 1), b"ME0000108001101\n"),  # the UTM-30LX capture
    (scip.TmCommand(1), b"TM1\n"),
    (scip.CrCommand(0), b"CR00\n"),
    (scip.SsCommand(115200), b"SS115200\n"),
    (scip.HsCommand(1), b"HS1\n"),
    (scip.VvCommand(), b"VV\n"),
    (scip.QtCommand("ab 1.x"), b"QT;ab 1.x\n"),
    (scip.MsCommand(44, 725, 2, 3, 10, "Hi@+_"), b"MS0044072502310;Hi@+_\n"),
])
def test_command_encoding_and_parsing(command, line):
    assert scip.encode_command(command) == line
    assert scip.parse_command(line[:-1], scip.HOST_RULES) == command
    assert type(scip.parse_command(line, scip.HOST_RULES)) is type(command)


def test_every_command_round_trips():
    for name, cls in scip.COMMANDS.items():
        command = cls()
        assert command.encode()[:2] == name.encode()
        assert scip.parse_command(command.encode(), scip.HOST_RULES) == command


@pytest.mark.parametrize(("line", "status"), [
    (b"%ST", "0E"), (b"XX", "0E"), (b"VVX", "0D"), (b"MD000007600100", "0C"), (b"MD00000760010000", "0D"),
    (b"MDa000076001000", "01"), (b"MD0000a76001000", "02"), (b"MD00000760a1000", "03"),
    (b"MD0000076101000", "04"), (b"MD0500040001000", "05"), (b"MD000007600100a", "07"),
    (b"MD00000760010a0", "07"), (b"MD0000076001a00", "06"), (b"GD0000076101", "04"), (b"GD0001000001", "05"),
    (b"TM3", "01"), (b"TM", "0C"), (b"SS11520a", "01"), (b"SS115201", "02"), (b"CR50", "02"), (b"HS2", "01"),
    (b"QT;" + b"a" * 17, "0G"), (b"QT;a!", "0H"),
])
def test_command_errors_carry_status(line, status):
    with pytest.raises(scip.ScipCommandError) as info:
        scip.parse_command(line)
    assert info.value.status == status
    assert info.value.raw == line


def test_rules_change_the_step_range():
    utm = scip.CommandRules(amin=0, amax=1080)
    assert scip.parse_command(b"ME0000108001101", utm) == MeCommand(0, 1080, 1, 1, 1)
    with pytest.raises(scip.ScipCommandError):
        scip.parse_command(b"ME0000108001101")


def test_command_config_errors():
    with pytest.raises(ConfigError, match="end"):
        MdCommand(100, 50)
    with pytest.raises(ConfigError, match="string"):
        scip.VvCommand("x" * 17)
    with pytest.raises(ConfigError, match="skip"):
        MdCommand(skip=10)


def test_md_echo_carries_remaining_count():
    assert MdCommand(0, 760, 1, 0, 5).echo(4) == b"MD0000076001004"
    assert MeCommand(0, 1080, 1, 1, 1).echo(0) == b"ME0000108001100"  # the UTM capture's data echo


# --- replies: golden captures ---
def test_vv_pp_ii_replies_decode_and_reencode_verbatim():
    deframer = ReplyDeframer()
    replies = deframer.feed(UXM_VV_REPLY + UXM_PP_REPLY + UXM_II_REPLY)
    assert [r.echo for r in replies] == [b"VV", b"PP", b"II"]
    vv, pp, ii = replies
    assert vv.items()["PROD"] == "SOKUIKI Sensor Tough-URG UXM-30LX-E"
    assert pp.items() == {"MODL": "UXM-30LX-E(Hokuyo Automatic Co.,Ltd.)", "DMIN": "100", "DMAX": "100000",
                          "ARES": "1440", "AMIN": "0", "AMAX": "760", "AFRT": "380", "SCAN": "1200"}
    assert ii.items()["MESM"] == "STANDARD(max:100000[mm])"
    assert ii.items()["TIME"] == "323D56"
    assert [r.encode() for r in replies] == [UXM_VV_REPLY, UXM_PP_REPLY, UXM_II_REPLY]
    assert scip.encode_kv_reply(b"PP", list(pp.items().items())) == UXM_PP_REPLY
    assert deframer.stats.frames == 3 and deframer.stats.dropped() == 0


def test_status_only_replies_of_the_captures():
    replies = ReplyDeframer().feed(UXM_CR_REPLY + UTM_BM_REPLY + UTM_ME_ACK)
    assert [(r.echo, r.status, r.lines) for r in replies] == [
        (b"CR00", "04", ()), (b"BM", "02", ()), (b"ME0000108001101", "00", ())]
    assert all(isinstance(r, ScipReply) for r in replies)
    assert scip.encode_reply(b"CR00", "04") == UXM_CR_REPLY


def test_tm1_replies_decode_to_increasing_timestamps():
    stream = b"".join(b"TM1\n00P\n" + s + b"\n\n" for s in UXM_TM1_STAMPS)
    stamps = [r.timestamp_ms() for r in ReplyDeframer().feed(stream)]
    assert len(stamps) == 10
    assert all(b >= a for a, b in itertools.pairwise(stamps))
    # '<'=12, 'S'=35, 'f'=54, 'k'=59: 12<<18 | 35<<12 | 54<<6 | 59
    assert stamps[0] == (12 << 18) | (35 << 12) | (54 << 6) | 59
    assert stamps[-1] - stamps[0] == 8  # <Sfk .. <Sg3: 54*64+59 -> 55*64+3


def test_gd_capture_lines_and_first_values():
    echo, status, stamp, *data = UXM_GD_REPLY_LINES
    assert echo == b"GD0000076001" and status == b"00P"
    assert scip.strip_checksum(stamp) == b"<Soa"
    assert [len(line) for line in data] == [65] * 35 + [44]
    first = scip.strip_checksum(data[0])
    # '05Q' = 0<<12 | 5<<6 | 33 = 353; '09<' = 9<<6 | 12 = 588; '0DO' = 20<<6 | 31 = 1311
    assert scip.decode_values(first[:12], 3).tolist() == [353, 353, 588, 1311]
    assert all(scip.strip_checksum(line) for line in data)


def test_gd_capture_decodes_to_a_scan():
    (reply,) = ReplyDeframer().feed(UXM_GD_REPLY)
    assert isinstance(reply, ScanReply)
    assert reply.command == GdCommand(0, 760, 1) and reply.status == "00" and reply.remaining is None
    assert reply.timestamp_ms == (12 << 18) | (35 << 12) | (63 << 6) | 49
    assert 0 < reply.timestamp_ms - UXM_II_TIME_BEFORE_GD < 1000  # taken just after the II
    assert reply.ranges.shape == (761,) and reply.intensities is None
    assert reply.ranges[:4].tolist() == [353, 353, 588, 1311]
    assert reply.ranges.min() >= 100 and reply.ranges.max() < 30000
    line = reply.scan_line(t_s=1.5)
    assert line.step_indices()[-1] == 760 and line.t_s == 1.5


def test_scan_encoder_reproduces_the_capture():
    (reply,) = ReplyDeframer().feed(UXM_GD_REPLY)
    assert scip.encode_scan_reply(reply.command, reply.timestamp_ms, reply.ranges) == UXM_GD_REPLY


def test_md_and_me_scan_round_trip():
    rng = np.random.default_rng(1)
    md = MdCommand(0, 760, 1, 0, 5)
    ranges = rng.integers(0, 60000, 761)
    wire = scip.encode_scan_reply(md, 0x1234567, ranges, remaining=3)
    assert wire.startswith(b"MD0000076001003\n99b\n")
    (scan,) = ReplyDeframer().feed(wire)
    assert scan.remaining == 3 and scan.status == "99" and scan.timestamp_ms == 0x1234567 % (1 << 24)
    assert np.array_equal(scan.ranges, ranges)
    me = MeCommand(0, 1080, 3, 0, 0)
    r, i = rng.integers(0, 60000, 361), rng.integers(0, 5000, 361)
    (scan,) = ReplyDeframer().feed(scip.encode_scan_reply(me, 77, r, i))
    assert np.array_equal(scan.ranges, r) and np.array_equal(scan.intensities, i)
    with pytest.raises(ConfigError):
        scip.encode_scan_reply(md, 0, ranges[:10])


# --- timestamps ---
def test_timestamp_wrap_helpers():
    stamps = [16777000, 16777200, 100, 300]
    assert scip.unwrap_timestamps(stamps).tolist() == [16777000, 16777200, 16777316, 16777516]
    assert scip.timestamp_diff_ms(100, 16777200) == 116
    assert scip.timestamp_diff_ms(16777200, 100) == -116
    assert scip.decode_timestamp(scip.encode_timestamp(16777216 + 5)) == 5


# --- deframer robustness ---
ALL_REPLIES = UXM_VV_REPLY + UXM_PP_REPLY + UXM_II_REPLY + UXM_CR_REPLY + UXM_GD_REPLY


@pytest.mark.parametrize("size", [1, 7, 64, 5000])
def test_deframer_chunk_sizes(size):
    deframer = ReplyDeframer()
    replies = _feed_all(deframer, ALL_REPLIES, size)
    assert [r.echo if isinstance(r, ScipReply) else b"scan" for r in replies] == [
        b"VV", b"PP", b"II", b"CR00", b"scan"]


def test_deframer_drops_bad_checksum_and_resynchronises():
    corrupt = bytearray(UXM_GD_REPLY)
    corrupt[200] = ord("0") if corrupt[200] != ord("0") else ord("1")
    deframer = ReplyDeframer()
    replies = deframer.feed(bytes(corrupt) + UXM_PP_REPLY)
    assert [r.echo for r in replies] == [b"PP"]
    assert deframer.stats.bad_checksum == 1 and deframer.stats.dropped_bytes == len(UXM_GD_REPLY)


def test_deframer_start_in_the_middle_and_garbage():
    deframer = ReplyDeframer()
    replies = deframer.feed(UXM_GD_REPLY[1000:] + b"\xff\x00garbage\n\n" + UXM_VV_REPLY)
    assert [r.echo for r in replies] == [b"VV"]
    assert deframer.stats.bad_frames + deframer.stats.bad_checksum == 2


def test_deframer_buffer_is_bounded():
    deframer = ReplyDeframer(max_reply_bytes=4096)
    for _ in range(50):
        assert deframer.feed(b"\x01" * 1000) == []
    assert deframer.stats.overflows > 0 and len(deframer._buf) <= 4096
    assert [r.echo for r in deframer.feed(b"\n\n" + UXM_VV_REPLY)] == [b"VV"]


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=600), st.integers(1, 50))
def test_fuzz_garbage_never_yields_bad_frames(garbage, size):
    deframer = ReplyDeframer(max_reply_bytes=512)
    for reply in _feed_all(deframer, garbage, size):
        if isinstance(reply, ScipReply):  # what passed re-encodes with correct checksums
            assert ReplyDeframer().feed(reply.encode())[0] == reply


@settings(max_examples=60, deadline=None)
@given(st.integers(0, len(ALL_REPLIES) - 1), st.binary(min_size=1, max_size=20))
def test_fuzz_corruption_inside_a_stream(position, noise):
    # Noise that breaks a reply's LF LF terminator merges it with the next reply, and both are
    # dropped: so two VV replies follow, and the deframer must be back in step by the last one.
    data = ALL_REPLIES[:position] + noise + ALL_REPLIES[position:] + UXM_VV_REPLY + UXM_VV_REPLY
    replies = ReplyDeframer().feed(data)
    assert isinstance(replies[-1], ScipReply) and replies[-1].echo == b"VV"  # resynchronised
    (clean,) = ReplyDeframer().feed(UXM_GD_REPLY)
    for reply in replies:
        if isinstance(reply, ScanReply):  # a scan that passes is the captured one, never a corrupted one
            assert np.array_equal(reply.ranges, clean.ranges)
        else:
            assert reply in ReplyDeframer().feed(ALL_REPLIES + UXM_VV_REPLY)


# --- device-side command deframer ---
def test_command_deframer_line_endings():
    deframer = CommandDeframer()
    lines = _feed_all(deframer, b"VV\nPP\r\nII\r\n\nTM1\rGD0000076001\n", 1)
    assert lines == [b"VV", b"PP", b"II", b"TM1", b"GD0000076001"]


def test_command_deframer_refuses_overlong_lines():
    deframer = CommandDeframer(max_line=64)
    assert deframer.feed(b"X" * 100 + b"\nVV\n") == [b"VV"]
    assert deframer.feed(b"Y" * 70) == []
    assert deframer.feed(b"YY\nQT\n") == [b"QT"]
    assert deframer.stats.overflows == 2 and deframer.stats.dropped_bytes == 101 + 73
