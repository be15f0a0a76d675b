"""SCIP 2.0 (Hokuyo UXM-30LX-EW): one import for the codec, the commands and the deframers."""

from __future__ import annotations

from estimator.protocols.deframing import DeframerStats
from estimator.protocols.scip_codec import (
    DATA_LINE_CHARS,
    TIMESTAMP_MOD,
    ScipChecksumError,
    checksum,
    decode_int,
    decode_kv_line,
    decode_timestamp,
    decode_values,
    encode_data_lines,
    encode_int,
    encode_kv_line,
    encode_kv_reply,
    encode_reply,
    encode_status,
    encode_timestamp,
    encode_values,
    join_data_lines,
    strip_checksum,
    timestamp_diff_ms,
    unwrap_timestamps,
    with_checksum,
)
from estimator.protocols.scip_commands import (
    COMMANDS,
    UXM_RULES,
    BmCommand,
    CommandRules,
    CrCommand,
    GdCommand,
    GeCommand,
    GsCommand,
    HsCommand,
    IiCommand,
    MdCommand,
    MeCommand,
    MsCommand,
    PpCommand,
    QtCommand,
    RbCommand,
    RsCommand,
    RtCommand,
    ScipCommand,
    ScipCommandError,
    SsCommand,
    TmCommand,
    VvCommand,
    encode_command,
)
from estimator.protocols.scip_deframer import (
    HOST_RULES,
    KV_COMMANDS,
    CommandDeframer,
    ReplyDeframer,
    ScanReply,
    ScipReply,
    decode_reply,
    encode_scan_reply,
)
from estimator.protocols.scip_parse import parse_command
from estimator.protocols.scip_status import (
    BitRateStatus,
    LaserStatus,
    MotorSpeedStatus,
    RebootStatus,
    ScanStatus,
    SensitivityStatus,
    Status,
    TimeStatus,
)

__all__ = [
    "COMMANDS", "DATA_LINE_CHARS", "HOST_RULES", "KV_COMMANDS", "TIMESTAMP_MOD", "UXM_RULES",
    "BitRateStatus", "BmCommand", "CommandDeframer", "CommandRules", "CrCommand", "DeframerStats",
    "GdCommand", "GeCommand", "GsCommand", "HsCommand", "IiCommand", "LaserStatus", "MdCommand",
    "MeCommand", "MotorSpeedStatus", "MsCommand", "PpCommand", "QtCommand", "RbCommand", "RebootStatus",
    "ReplyDeframer", "RsCommand", "RtCommand", "ScanReply", "ScanStatus", "ScipChecksumError",
    "ScipCommand", "ScipCommandError", "ScipReply", "SensitivityStatus", "SsCommand", "Status",
    "TimeStatus", "TmCommand", "VvCommand", "checksum", "decode_int", "decode_kv_line", "decode_reply",
    "decode_timestamp", "decode_values", "encode_command", "encode_data_lines", "encode_int",
    "encode_kv_line", "encode_kv_reply", "encode_reply", "encode_scan_reply", "encode_status",
    "encode_timestamp", "encode_values", "join_data_lines", "parse_command", "strip_checksum",
    "timestamp_diff_ms", "unwrap_timestamps", "with_checksum",
]
