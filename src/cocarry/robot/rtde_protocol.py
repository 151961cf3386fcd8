"""The RTDE wire format (protocol version 2), for the emulator's server and the client's pre-flight.

Universal Robots' Real-Time Data Exchange runs on TCP port 30004. Every message is a 3-byte
header — ``uint16`` total size (header included, big endian) and a ``uint8`` type — and a body.
The types (ASCII letters) and bodies used here are those of the RTDE guide and of the ur_rtde
1.6.5 client (``src/rtde.cpp``):

=====  =====================  ===============================================================
type   name                   body (client -> controller / controller -> client)
=====  =====================  ===============================================================
``V``  request protocol ver.  ``uint16`` version / ``uint8`` accepted
``v``  get URControl version  (empty) / ``uint32`` major, minor, bugfix, build
``M``  text message           controller -> client: ``uint8`` len, message, ``uint8`` len,
                              source, ``uint8`` warning level (v2)
``O``  setup outputs          ``double`` frequency, comma-separated names / ``uint8`` recipe id,
                              comma-separated types (``NOT_FOUND`` for unknown names)
``I``  setup inputs           comma-separated names / ``uint8`` recipe id, types (``IN_USE``,
                              ``NOT_FOUND``)
``S``  start                  (empty) / ``uint8`` success
``P``  pause                  (empty) / ``uint8`` success
``U``  data package           ``uint8`` recipe id, then the recipe's fields packed big endian
=====  =====================  ===============================================================

No Python library implements the *controller* side of RTDE (UR's ``rtde`` client library and
ur_rtde are clients only), so this is written by hand; the client classes of ur_rtde 1.6.5 are
the test that it is right (tests/rtde/test_emulator_protocol.py).
"""

from __future__ import annotations

import socket
import struct
import time
from dataclasses import dataclass

__all__ = [
    "HEADER",
    "INPUT_TYPES",
    "OUTPUT_TYPES",
    "PROTOCOL_VERSION",
    "Recipe",
    "RtdeProtocolError",
    "TYPE_FORMATS",
    "pack_message",
    "read_message",
    "text_message",
]

HEADER = struct.Struct(">HB")
PROTOCOL_VERSION = 2

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")
MESSAGE_TYPES = frozenset((REQUEST_PROTOCOL_VERSION, GET_URCONTROL_VERSION, TEXT_MESSAGE,
                           DATA_PACKAGE, SETUP_OUTPUTS, SETUP_INPUTS, START, PAUSE))

# RTDE type name -> struct format (big endian, no header)
TYPE_FORMATS = {
    "BOOL": "?", "UINT8": "B", "UINT32": "I", "UINT64": "Q", "INT32": "i", "DOUBLE": "d",
    "VECTOR3D": "3d", "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I",
}
_N_VALUES = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}


def _output_types() -> dict[str, str]:
    t = dict.fromkeys(("timestamp", "actual_execution_time", "speed_scaling",
                       "target_speed_fraction", "actual_momentum", "actual_main_voltage",
                       "actual_robot_voltage", "actual_robot_current", "standard_analog_input0",
                       "standard_analog_input1", "standard_analog_output0",
                       "standard_analog_output1", "payload", "tool_analog_input0",
                       "tool_analog_input1", "tool_output_current", "tool_temperature"),
                      "DOUBLE")
    t.update(dict.fromkeys((
        "target_q", "target_qd", "target_qdd", "target_current", "target_moment", "actual_q",
        "actual_qd", "actual_qdd", "actual_current", "actual_current_as_torque", "actual_moment",
        "joint_control_output", "actual_TCP_pose", "actual_TCP_speed", "actual_TCP_force",
        "target_TCP_pose", "target_TCP_speed", "joint_temperatures", "actual_joint_voltage",
        "ft_raw_wrench", "payload_inertia", "tcp_offset"), "VECTOR6D"))
    t.update(dict.fromkeys(("actual_tool_accelerometer", "payload_cog", "elbow_position",
                            "elbow_velocity"), "VECTOR3D"))
    t.update(dict.fromkeys(("actual_digital_input_bits", "actual_digital_output_bits"), "UINT64"))
    t.update(dict.fromkeys(("robot_mode", "safety_mode", "safety_status"), "INT32"))
    t.update(dict.fromkeys(("runtime_state", "robot_status_bits", "safety_status_bits",
                            "output_bit_registers0_to_31", "output_bit_registers32_to_63",
                            "tool_mode", "analog_io_types", "io_current"), "UINT32"))
    t["joint_mode"] = "VECTOR6INT32"
    for i in range(48):
        t[f"output_int_register_{i}"] = "INT32"
        t[f"output_double_register_{i}"] = "DOUBLE"
        t[f"input_int_register_{i}"] = "INT32"
        t[f"input_double_register_{i}"] = "DOUBLE"
    return t


OUTPUT_TYPES: dict[str, str] = _output_types()
"""Output (controller -> client) variables and their RTDE types (RTDE guide, PolyScope 5)."""

INPUT_TYPES: dict[str, str] = {
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
    **{f"input_bit_register_{i}": "BOOL" for i in range(64, 128)},
    "external_force_torque": "VECTOR6D",
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8", "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8", "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
}
"""Input (client -> controller) variables and their RTDE types."""


class RtdeProtocolError(ConnectionError):
    """The peer sent something that is not RTDE (or closed the connection mid-message)."""


@dataclass
class Recipe:
    """An output or input recipe: names, their RTDE types and the struct that packs a package."""

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    frequency: float = 0.0

    def __post_init__(self):
        self._struct = struct.Struct(">B" + "".join(TYPE_FORMATS[t] for t in self.types))

    @property
    def size(self) -> int:
        """Bytes of a data package body (recipe id included)."""
        return self._struct.size

    def pack(self, values: dict) -> bytes:
        """A complete ``U`` message for ``values[name]`` of every field."""
        flat = [self.recipe_id]
        for name, typ in zip(self.names, self.types, strict=True):
            v = values[name]
            if typ in _N_VALUES:
                flat.extend(v)
            else:
                flat.append(v)
        return pack_message(DATA_PACKAGE, self._struct.pack(*flat))

    def unpack(self, body: bytes) -> dict:
        """``{name: value}`` of a data package body (recipe id first)."""
        vals = self._struct.unpack(body)
        out, i = {}, 1
        for name, typ in zip(self.names, self.types, strict=True):
            n = _N_VALUES.get(typ, 1)
            out[name] = vals[i] if n == 1 else list(vals[i:i + n])
            i += n
        return out


def pack_message(msg_type: int, body: bytes = b"") -> bytes:
    """Header + body."""
    return HEADER.pack(HEADER.size + len(body), msg_type) + body


def text_message(message: str, source: str = "cocarry-emulator", level: int = 1) -> bytes:
    """A protocol-v2 ``M`` message (level 0 exception, 1 error, 2 warning, 3 info)."""
    m = message.encode()[:255]
    s = source.encode()[:255]
    return pack_message(TEXT_MESSAGE, bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level]))


def _recv_exact(sock: socket.socket, n: int, deadline: float | None) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            sock.settimeout(left)
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise RtdeProtocolError("connection closed")
        buf += chunk
    return bytes(buf)


def read_message(sock: socket.socket, deadline: float | None = None) -> tuple[int, bytes]:
    """``(type, body)`` of the next message; ``TimeoutError`` past ``deadline`` (monotonic);
    :class:`RtdeProtocolError` for a closed connection or a header that is not RTDE."""
    size, msg_type = HEADER.unpack(_recv_exact(sock, HEADER.size, deadline))
    if size < HEADER.size or msg_type not in MESSAGE_TYPES:
        raise RtdeProtocolError(f"not an RTDE message (header bytes size={size}, "
                                f"type={msg_type})")
    return msg_type, _recv_exact(sock, size - HEADER.size, deadline)
