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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("hlo")
    parser.add_argument("fusion")
    parser.add_argument("--top", type=int, default=40)
    args = parser.parse_args()
    text = gzip.open(args.hlo, "rt").read() if args.hlo.endswith(".gz") else open(args.hlo).read()
    comps = computations(text)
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
        src = re.search(r'source_file="([^"]+)" source_line=(\d+)', line)
        if src:
            sources[f"{src.group(1).rsplit('/', 3)[-1]}:{src.group(2)}"] += 1
        op = re.search(r'op_name="([^"]+)"', line)
        if op:
            names[re.sub(r"\[.*?\]", "", op.group(1)).split("/")[-1]] += 1
    print(f"{called}: {len(body)} instructions")
    print("parameters:", [l.split("=")[1].split(" parameter")[0].strip() for l in body if " parameter(" in l][:30])
    print("root:", next((l.strip()[:300] for l in body if "ROOT" in l), None))
    for title, counter in (("opcodes", opcodes), ("source lines", sources), ("op names", names)):
        print(f"-- {title}")
        for key, n in counter.most_common(args.top):
            print(f"{n:6d}  {key}")


if __name__ == "__main__":
    main()
