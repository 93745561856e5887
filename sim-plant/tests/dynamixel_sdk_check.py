"""Drives the sim-plant's wire face with the ROBOTIS dynamixel-sdk (an outside Protocol 1.0 client).

Usage: python3 dynamixel_sdk_check.py PORT. Prints one line per check and exits non-zero on the
first failure, so the Rust test that runs it can show what went wrong.
"""
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncWrite, PacketHandler, PortHandler

IDS = [1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12]


def check(cond, what):
    if not cond:
        print("FAIL:", what, flush=True)
        sys.exit(1)
    print("ok:", what, flush=True)


port = PortHandler(sys.argv[1])
ph = PacketHandler(1.0)
check(port.openPort(), "open the port")
check(port.setBaudRate(1000000), "1 Mbps")

for dxl_id in IDS:
    model, result, error = ph.ping(port, dxl_id)
    check(result == COMM_SUCCESS and error == 0 and model == 12, f"ping {dxl_id}: model {model}")

_, result, _ = ph.ping(port, 42)
check(result != COMM_SUCCESS, "ID 42 is absent")

model, result, error = ph.read2ByteTxRx(port, 13, 0)
check(result == COMM_SUCCESS and model == 12, "read the model number of 13")

result, error = ph.write1ByteTxRx(port, 13, 24, 1)
check(result == COMM_SUCCESS and error == 0, "torque enable 13")

start, result, _ = ph.read2ByteTxRx(port, 13, 36)
check(result == COMM_SUCCESS, f"present position of 13: {start}")
goal = start - 150
result, error = ph.write2ByteTxRx(port, 13, 30, goal)
check(result == COMM_SUCCESS and error == 0, f"goal {goal} for 13")

deadline = time.monotonic() + 5.0
now = start
while time.monotonic() < deadline:
    now, result, _ = ph.read2ByteTxRx(port, 13, 36)
    if abs(now - goal) <= 3:
        break
    time.sleep(0.05)
check(abs(now - goal) <= 3, f"13 reached {goal} (at {now})")

sync = GroupSyncWrite(port, ph, 30, 2)
targets = {}
for dxl_id in (14, 1, 2):
    p, _, _ = ph.read2ByteTxRx(port, dxl_id, 36)
    targets[dxl_id] = p - 60
    check(sync.addParam(dxl_id, [targets[dxl_id] & 0xFF, targets[dxl_id] >> 8]), f"sync entry {dxl_id}")
check(sync.txPacket() == COMM_SUCCESS, "SYNC_WRITE sent")
deadline = time.monotonic() + 5.0
done = False
while time.monotonic() < deadline and not done:
    done = all(abs(ph.read2ByteTxRx(port, i, 36)[0] - g) <= 3 for i, g in targets.items())
    time.sleep(0.05)
check(done, f"SYNC_WRITE moved {sorted(targets)}")

result, error = ph.write2ByteTxRx(port, 13, 36, 0)
check(result == COMM_SUCCESS and error & 0x08, "writing present position is a range error")

port.closePort()
print("all checks passed", flush=True)
