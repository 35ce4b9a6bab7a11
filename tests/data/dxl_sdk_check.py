"""Drives a simulated Kaspar 1C with ROBOTIS's Dynamixel SDK, as a researcher's own tools would, and prints
what the servos said as one JSON object (read by tests/robot_process.rs)."""
import json
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

port = PortHandler(sys.argv[1])
assert port.openPort() and port.setBaudRate(115200)
dxl = PacketHandler(1.0)
out = {"pings": {}, "cw": None, "ccw": None}
for i in range(1, 18):
    model, result, error = dxl.ping(port, i)
    out["pings"][str(i)] = model if result == COMM_SUCCESS else None


def read2(addr):
    value, result, error = dxl.read2ByteTxRx(port, 9, addr)
    assert result == COMM_SUCCESS, dxl.getTxRxResult(result)
    return value


def write2(addr, value):
    result, error = dxl.write2ByteTxRx(port, 9, addr, value)
    assert result == COMM_SUCCESS, dxl.getTxRxResult(result)


out["cw"] = read2(6)
out["ccw"] = read2(8)
# speed 0: no speed control, the servo goes as fast as it can
write2(32, 0)
write2(30, 712)
time.sleep(0.3)
out["after_speed_0"] = read2(36)
# a set speed: 20 units (13 deg/s) back towards 512, a second later about 40 steps along
write2(32, 20)
write2(30, 512)
time.sleep(1.0)
out["after_speed_20"] = read2(36)
out["moving"] = dxl.read1ByteTxRx(port, 9, 46)[0]
port.closePort()
print(json.dumps(out))
