"""python-can's in-process virtual bus, with a cheaper copy per receiver.

python-can's `VirtualBus.send` hands each receiver `deepcopy(message)`: 6.5 µs a frame on this
VM, about a third of a frame's whole cost in a lock-step tick. A field-by-field copy (a new
`can.Message` with its own bytearray) is 1.5 µs and as safe: a receiver that writes to its
message's data or channel touches only its own copy. A poll of an empty bus (timeout 0, half
of a lock-step tick's receives) returns at once instead of through python-can's receive loop
and the queue's lock (1.8 -> 0.3 µs). The channel registry is python-can's, so
a peer opened with `can.Bus(interface="virtual", channel=...)` in the same process (a user's
controller, `hil.testing.serve`) hears these frames and is heard, as before.
"""

import queue
import time

import can
from can.interfaces.virtual import VirtualBus


class LeanVirtualBus(VirtualBus):
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """As python-can's `VirtualBus.send`: each other bus on the channel (and this one with
        `receive_own_messages`) gets a copy stamped with the send time, this channel, and
        `is_rx` unless it is the sender's own."""
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(
                timestamp=timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
                channel=self.channel_id,
                dlc=msg.dlc,
                data=bytearray(msg.data),
                is_fd=msg.is_fd,
                is_rx=bus_queue is not self.queue,
                bitrate_switch=msg.bitrate_switch,
                error_state_indicator=msg.error_state_indicator,
            )
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if timeout == 0 and not self.queue.queue:  # the queue's deque: nothing waiting
            self._check_if_open()
            return None
        return super().recv(timeout)
