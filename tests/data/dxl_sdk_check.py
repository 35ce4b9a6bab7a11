"""Drives a simulated Kaspar with ROBOTIS's Dynamixel SDK, as a researcher's own tools would, and prints what
the servos said as one JSON object (read by tests/robot_process.rs).

Usage: dxl_sdk_check.py PORT [1.0|2.0]. Protocol 1.0 expects AX-12s (Kaspar 1C), 2.0 XM430s, servo 9 in both."""
import json
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

port = PortHandler(sys.argv[1])
protocol = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
assert port.openPort() and port.setBaudRate(115200)
dxl = PacketHandler(protocol)
out = {"pings": {}}
for i in range(1, 18):
    model, result, error = dxl.ping(port, i)
    out["pings"][str(i)] = model if result == COMM_SUCCESS else None


def check(result, error):
    assert result == COMM_SUCCESS, dxl.getTxRxResult(result)
    assert error == 0, dxl.getRxPacketError(error)


def read(size, addr):
    fn = {1: dxl.read1ByteTxRx, 2: dxl.read2ByteTxRx, 4: dxl.read4ByteTxRx}[size]
    value, result, error = fn(port, 9, addr)
    check(result, error)
    return value


def write(size, addr, value):
    fn = {1: dxl.write1ByteTxRx, 2: dxl.write2ByteTxRx, 4: dxl.write4ByteTxRx}[size]
    check(*fn(port, 9, addr, value))


if protocol == 1.0:
    out["cw"] = read(2, 6)
    out["ccw"] = read(2, 8)
    # speed 0: no speed control, the servo goes as fast as it can
    write(2, 32, 0)
    write(2, 30, 712)
    time.sleep(0.3)
    out["after_speed_0"] = read(2, 36)
    # a set speed: 20 units (13 deg/s) back towards 512, a second later about 45 steps along
    write(2, 32, 20)
    write(2, 30, 512)
    time.sleep(1.0)
    out["after_speed_20"] = read(2, 36)
    out["moving"] = read(1, 46)
else:
    out["id"] = read(1, 7)
    out["operating_mode"] = read(1, 11)
    out["velocity_limit"] = read(4, 44)
    out["max_position"] = read(4, 48)
    out["min_position"] = read(4, 52)
    start = read(4, 132)
    out["start"] = start
    # torque off: an X-series servo does not move for a goal
    write(4, 116, start + 500)
    time.sleep(0.2)
    out["torque_off_after_goal"] = read(4, 132)
    write(1, 64, 1)
    # profile velocity 0: as fast as the velocity limit allows (45.8 rpm, 3127 steps/s)
    write(4, 112, 0)
    write(4, 116, start + 500)
    time.sleep(0.4)
    out["after_velocity_0"] = read(4, 132)
    # profile velocity 20 (4.58 rpm, 313 steps/s) back towards the start: a second later about 313 along
    write(4, 112, 20)
    write(4, 116, start)
    time.sleep(1.0)
    out["after_velocity_20"] = read(4, 132)
    out["moving"] = read(1, 122)
port.closePort()
print(json.dumps(out))
