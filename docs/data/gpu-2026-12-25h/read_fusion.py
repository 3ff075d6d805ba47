"""What one fusion of an optimised HLO text computes: its fused computation's instructions by opcode,
shapes of its parameters and outputs, and the JAX source lines (metadata) its instructions come from.

    python docs/data/gpu-2026-12-25h/read_fusion.py HLO.txt.gz loop_slice_fusion [--top 40]
"""
import argparse
import collections
import gzip
import re

INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%(\S+) = (.+?) (\w[\w-]*)\((.*)$")


def computations(text: str) -> dict[str, list[str]]:
    """Computation name -> its instruction lines."""
    out, name = {}, None
    for line in text.splitlines():
        head = re.match(r"^(?:ENTRY )?%(\S+) .*\{\s*$", line)
        if head:
            name = head.group(1)
            out[name] = []
        elif line.startswith("}"):
            name = None
        elif name is not None:
            out[name].append(line)
    return out


def source_frames(text: str) -> dict[int, str]:
    """stack_frame_id -> the innermost user frame as ``file:line function`` (from the tables an
    HLO text carries after its module line)."""
    tables, table = {}, None
    for line in text.splitlines():
        if line in ("FileNames", "FunctionNames", "FileLocations", "StackFrames"):
            table = tables.setdefault(line, {})
        elif not line.strip() or line.startswith(("HloModule", "ENTRY", "%")):
            table = None
        elif table is not None:
            key, value = line.split(" ", 1)
            table[int(key)] = value.strip('"')
    field = lambda entry, name: int(re.search(rf"{name}=(\d+)", entry).group(1))
    def location(frame: int) -> str:
        entry = tables["FileLocations"][field(tables["StackFrames"][frame], "file_location_id")]
        file = tables["FileNames"][field(entry, "file_name_id")].rsplit("/", 2)[-1]
        return f"{file}:{field(entry, 'line')} {tables['FunctionNames'][field(entry, 'function_name_id')]}"
    return {frame: location(frame) for frame in tables.get("StackFrames", {})}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("hlo")
    parser.add_argument("fusion")
    parser.add_argument("--top", type=int, default=40)
    parser.add_argument("--depth", type=int, default=3, help="name-stack levels shown per op name")
    args = parser.parse_args()
    text = gzip.open(args.hlo, "rt").read() if args.hlo.endswith(".gz") else open(args.hlo).read()
    comps = computations(text)
    frames = source_frames(text)
    call = next(l for body in comps.values() for l in body if re.match(rf"^\s*(?:ROOT )?%{re.escape(args.fusion)} = ", l))
    print("call:", call.strip()[:600])
    called = re.search(r"calls=%([\w.\-]+)", call).group(1)
    body = comps[called]
    opcodes = collections.Counter()
    sources = collections.Counter()
    names = collections.Counter()
    for line in body:
        m = INSTRUCTION.match(line)
        if not m:
            continue
        opcodes[m.group(3)] += 1
        frame = re.search(r"stack_frame_id=(\d+)", line)
        if frame:
            sources[frames.get(int(frame.group(1)), "?")] += 1
        op = re.search(r'op_name="([^"]+)"', line)
        if op:
            path = [part for part in re.sub(r"\[.*?\]", "", op.group(1)).split("/")
                    if part not in ("vmap()", "closed_call", "body", "while")]
            names["/".join(path[-args.depth - 1:])] += 1
    print(f"{called}: {len(body)} instructions")
    print("parameters:", [l.split("=")[1].split(" parameter")[0].strip() for l in body if " parameter(" in l][:30])
    print("root:", next((l.strip()[:300] for l in body if "ROOT" in l), None))
    for title, counter in (("opcodes", opcodes), ("source lines", sources), ("op names", names)):
        print(f"-- {title}")
        for key, n in counter.most_common(args.top):
            print(f"{n:6d}  {key}")


if __name__ == "__main__":
    main()
