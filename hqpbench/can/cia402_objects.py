"""CiA 301 / CiA 402 names: object indices, COB-ID bases, controlwords and statewords, once.

The master (``cia402``), the emulated drives (``drive_sim``) and the EDS writer (``eds``) all
say these by name; the values are the standards' (CiA 301 for communication, CiA 402 for the
drive profile, cyclic synchronous position mode).
"""

from __future__ import annotations

# -- object dictionary: communication (CiA 301) -------------------------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
PRODUCER_HEARTBEAT = 0x1017  # [ms]
IDENTITY = 0x1018
RPDO1_COMMUNICATION, RPDO1_MAPPING = 0x1400, 0x1600
TPDO1_COMMUNICATION, TPDO1_MAPPING = 0x1800, 0x1A00

# -- object dictionary: drive profile (CiA 402) -------------------------------------------------
CONTROLWORD = 0x6040  # U16
STATUSWORD = 0x6041  # U16
MODES_OF_OPERATION = 0x6060  # I8
MODES_OF_OPERATION_DISPLAY = 0x6061  # I8
POSITION_ACTUAL = 0x6064  # I32 [increments]
TARGET_POSITION = 0x607A  # I32 [increments]
ENCODER_RESOLUTION = 0x608F  # sub1 increments, sub2 motor revolutions
VELOCITY_OFFSET = 0x60B1  # I32 [increments/s]
INTERPOLATION_PERIOD = 0x60C2  # sub1 value U8, sub2 index (power of ten) I8
REQUIRED = (CONTROLWORD, STATUSWORD, TARGET_POSITION, POSITION_ACTUAL)  # what a CSP drive cannot do without

CSP_MODE = 8  # modes of operation: cyclic synchronous position
SERVO_DRIVE_TYPE = 0x00020192  # device type: CiA 402, servo drive

# -- COB-IDs (pre-defined connection set) -------------------------------------------------------
SYNC_COB = 0x080
EMCY_BASE = 0x080  # + node id
TPDO1_BASE = 0x180  # + node id
RPDO1_BASE = 0x200  # + node id

# -- controlword commands (CiA 402, Table 27) ---------------------------------------------------
SHUTDOWN, SWITCH_ON, ENABLE_OPERATION, FAULT_RESET = 0x06, 0x07, 0x0F, 0x80
COMMAND_MASK = 0x8F  # the controlword bits that select a transition

# -- statusword (CiA 402, Table 30): (mask, value) of each state ----------------------------------
STATES = {
    "not ready to switch on": (0x4F, 0x00), "switch on disabled": (0x4F, 0x40), "ready to switch on": (0x6F, 0x21),
    "switched on": (0x6F, 0x23), "operation enabled": (0x6F, 0x27), "quick stop active": (0x6F, 0x07),
    "fault reaction active": (0x4F, 0x0F), "fault": (0x4F, 0x08),
}
FAULT_BIT = 0x0008
# the statusword an emulated drive shows in each state it walks through
SWITCH_ON_DISABLED_WORD, READY_WORD, SWITCHED_ON_WORD, ENABLED_WORD, FAULT_WORD = 0x0040, 0x0021, 0x0023, 0x0027, 0x0008

# -- EMCY ---------------------------------------------------------------------------------------
EMCY_DEVICE_HARDWARE = 0x5530  # "device hardware: EEPROM": the code the emulator's injected fault sends


def state_of(statusword: int) -> str:
    """The CiA 402 state a statusword shows, by name."""
    for name, (mask, value) in STATES.items():
        if statusword & mask == value:
            return name
    return f"unknown (statusword {statusword:#06x})"
