#!/usr/bin/env python3
"""How much SAH one greedy pass of tree rotations would remove from a saved tree.

Reads a tree written by `hlbvh build --out FILE` (docs/FORMAT.md), then visits its inner nodes
children first and, at each, keeps the best of the rotations of Kensler (2008) that lower the
summed half areas of the node's children: a child swapped with a grandchild on the other side,
or two grandchildren swapped across. Leaves stay as they are; only inner nodes move. Prints the
SAH cost (as `hlbvh::sah_cost`: traversal and intersection cost 1, over the root's area) before
and after, so a change to the builder can be judged by how far its trees are from this local
optimum. Pure Python: a few seconds per 100K nodes.

    python3 bench/rotation_gain.py TREE.bvh [--max-prims N] [--min-prims N] [--keep-order | --across-only]

--max-prims / --min-prims rotate only at nodes with at most / at least that many primitives
below; --keep-order allows only the two rotations that keep the leaves' left-to-right order;
--across-only only the swaps of two grandchildren across, which keep every subtree's depth.
"""
import argparse
import struct
import sys

LEAF = 0x80000000


def load(path):
    data = open(path, "rb").read()
    if len(data) < 48 or data[:8] != b"HLBVHBIN":
        sys.exit(f"{path}: not an hlbvh tree file")
    num_nodes = struct.unpack_from("<Q", data, 16)[0]
    if len(data) < 48 + 32 * num_nodes:
        sys.exit(f"{path}: truncated")
    return [struct.unpack_from("<6f2I", data, 48 + 32 * i) for i in range(num_nodes)]


def half_area(b):
    x, y, z = max(b[3] - b[0], 0.0), max(b[4] - b[1], 0.0), max(b[5] - b[2], 0.0)
    return x * y + y * z + z * x


def union(a, b):
    return (min(a[0], b[0]), min(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]), max(a[4], b[4]), max(a[5], b[5]))


class Tree:
    def __init__(self, nodes):
        self.box = [n[:6] for n in nodes]
        self.leaf = [bool(n[7] & LEAF) for n in nodes]
        self.count = [n[7] & ~LEAF if (n[7] & LEAF) else 0 for n in nodes]
        self.child = [None if (n[7] & LEAF) else [n[6], n[7]] for n in nodes]

    def postorder(self):
        order, stack = [], [0]
        while stack:
            x = stack.pop()
            order.append(x)
            if self.child[x]:
                stack.extend(self.child[x])
        return order[::-1]

    def sah(self):
        if not self.box:
            return 0.0
        total = sum(half_area(self.box[x]) * (self.count[x] if self.leaf[x] else 1) for x in self.postorder())
        root = half_area(self.box[0])
        return total / root if root > 0 else 0.0

    def rotate(self, x, keep_order, across_only=False):
        """Applies node x's best rotation; returns whether there was one."""
        l, r = self.child[x]
        box, area = self.box, lambda p, q: half_area(union(box[p], box[q]))
        best, choice = 0.0, None
        if self.child[l] and not across_only:
            a, b = self.child[l]
            moves = [(a, b)] if keep_order else [(a, b), (b, a)]
            for stay, move in moves:  # x = (stay, l'), l' = (move, r)
                gain = area(move, r) - half_area(box[l])
                if gain < best:
                    best, choice = gain, ("left", stay, move)
        if self.child[r] and not across_only:
            c, d = self.child[r]
            moves = [(d, c)] if keep_order else [(d, c), (c, d)]
            for stay, move in moves:  # x = (r', stay), r' = (l, move)
                gain = area(l, move) - half_area(box[r])
                if gain < best:
                    best, choice = gain, ("right", stay, move)
        if not keep_order and self.child[l] and self.child[r]:
            a, b = self.child[l]
            c, d = self.child[r]
            for p, rest in ((c, (b, d)), (d, (c, b))):  # l' = (a, p), r' = rest
                gain = area(a, p) + area(*rest) - half_area(box[l]) - half_area(box[r])
                if gain < best:
                    best, choice = gain, ("across", (a, p), rest)
        if choice is None:
            return False
        if choice[0] == "left":
            _, stay, move = choice
            self.child[l], self.box[l] = [move, r], union(box[move], box[r])
            self.child[x] = [stay, l]
        elif choice[0] == "right":
            _, stay, move = choice
            self.child[r], self.box[r] = [l, move], union(box[l], box[move])
            self.child[x] = [r, stay]
        else:
            _, (p1, p2), (q1, q2) = choice
            self.child[l], self.box[l] = [p1, p2], union(box[p1], box[p2])
            self.child[r], self.box[r] = [q1, q2], union(box[q1], box[q2])
        return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tree")
    ap.add_argument("--max-prims", type=int, default=None)
    ap.add_argument("--min-prims", type=int, default=0)
    ap.add_argument("--keep-order", action="store_true")
    ap.add_argument("--across-only", action="store_true")
    args = ap.parse_args()
    t = Tree(load(args.tree))
    before = t.sah()
    prims = {}
    rotations = 0
    for x in t.postorder():
        if t.leaf[x]:
            prims[x] = t.count[x]
            continue
        below = prims[t.child[x][0]] + prims[t.child[x][1]]
        prims[x] = below
        if below < args.min_prims or (args.max_prims is not None and below > args.max_prims):
            continue
        rotations += t.rotate(x, args.keep_order, args.across_only)
    after = t.sah()
    ratio = after / before if before > 0 else 1.0
    print(f"{args.tree}: SAH {before:.4f} -> {after:.4f} ({ratio:.4f}), {rotations} rotations "
          f"of {sum(1 for c in t.child if c)} inner nodes")


if __name__ == "__main__":
    main()
