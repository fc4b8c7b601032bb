"""The cost of one episode's TensorBoard event: cgrl_sumo's pure-Python writer against
torch.utils.tensorboard's SummaryWriter (which needs the tensorboard package), eight scalars
an event as the trainer writes them, and the files read back with TensorBoard's reader.

    python benchmarks/tensorboard_writer.py --events 2000
"""

from __future__ import annotations

import argparse
import tempfile
import time

from cgrl_sumo.learn.tensorboard import EventWriter

TAGS = ("train/return", "train/collision_pct_last100", "train/arrival_pct_last100", "train/td_loss", "train/loss",
        "train/epsilon", "train/updates_per_s", "train/mean_speed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=2000)
    args = parser.parse_args()
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    for name in ("cgrl_sumo EventWriter", "torch SummaryWriter"):
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            writer = EventWriter(folder) if name.startswith("cgrl") else SummaryWriter(folder)
            opened = time.perf_counter() - start
            start = time.perf_counter()
            for step in range(args.events):
                scalars = {tag: step * 0.5 + k for k, tag in enumerate(TAGS)}
                if isinstance(writer, EventWriter):
                    writer.add_scalars(step, scalars)
                    writer.flush()
                else:
                    for tag, value in scalars.items():
                        writer.add_scalar(tag, value, step)
                    writer.flush()
            per_event = (time.perf_counter() - start) / args.events * 1e6
            writer.close()
            events = EventAccumulator(folder)
            events.Reload()
            points = len(events.Scalars(TAGS[0]))
            print(f"{name:>22}: open {opened * 1e3:6.1f} ms, {per_event:7.1f} us per episode's event (8 scalars, flushed), "
                  f"{points} points read back")


if __name__ == "__main__":
    main()
