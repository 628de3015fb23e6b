#!/usr/bin/env python3
"""Builds YOLOv8n-architecture ONNX models with seeded random weights, and the
onnxruntime reference outputs that hansel-detect's tests compare tract against.

The graph is the one ultralytics exports for YOLOv8n (detect): Conv (BatchNorm folded
into the convolution) + SiLU, C2f blocks, SPPF, the upsample/concat neck (PAN-FPN) and
the decoupled head with DFL (reg_max 16), decoded in the graph to
1 x (4 + classes) x anchors: rows 0..4 are cx, cy, w, h in input pixels, the rest the
class scores after the sigmoid. Input "images" 1 x 3 x S x S (RGB in [0, 1]),
output "output0"; ultralytics' metadata_props (names, stride, imgsz, task, ...).

No trained weights ship anywhere in this project: these models detect nothing real.
They exist to exercise the loader, the decoder and the backends at the true shapes
(and, with --full, at the true cost: 3.2 M parameters, 8.7 GFLOPs at 640).

Usage (needs: pip install onnx numpy onnxruntime):
    python3 scripts/make_yolov8_fixture.py            # the committed test fixtures
    python3 scripts/make_yolov8_fixture.py --full     # n-width models for benchmarks,
                                                      # target/yolo/yolov8n-random-{640,320}.onnx

The committed fixtures (crates/hansel-detect/fixtures/) are:
    yolov8-w8-640.onnx, yolov8-w8-320.onnx   width 1/8 of n (a few hundred kB)
    yolov8-w8-640.ref.json, ...-320.ref.json onnxruntime's output on the deterministic
                                             input below: a fixed subset of entries
                                             plus summary statistics
    bad-output.onnx                          a tiny model whose output is 1 x 10 x 7
The deterministic input (the Rust tests re-create it exactly): for pixel (x, y) of an
S x S image and channel c in 0..3,
    v = (x * 7 + y * 13 + c * 61 + ((x * y) % 97)) % 256, input = float32(v) / 255.
"""

import argparse
import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

try:
    import onnxruntime as ort
except ImportError:  # the script still writes models; the references need it
    ort = None

REG_MAX = 16
CLASS_BIAS = -6.0
CLASS_W_SCALE = 25.0
COCO = [
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck",
    "boat", "traffic light", "fire hydrant", "stop sign", "parking meter", "bench",
    "bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra",
    "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee", "skis",
    "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard",
    "surfboard", "tennis racket", "bottle", "wine glass", "cup", "fork", "knife",
    "spoon", "bowl", "banana", "apple", "sandwich", "orange", "broccoli", "carrot",
    "hot dog", "pizza", "donut", "cake", "chair", "couch", "potted plant", "bed",
    "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book",
    "clock", "vase", "scissors", "teddy bear", "hair drier", "toothbrush",
]


class Graph:
    """A tiny ONNX graph builder: nodes, initializers, unique names."""

    def __init__(self, rng):
        self.rng = rng
        self.nodes = []
        self.inits = []
        self.n = 0

    def name(self, p):
        self.n += 1
        return f"{p}_{self.n}"

    def const(self, arr, p="c"):
        nm = self.name(p)
        self.inits.append(numpy_helper.from_array(np.asarray(arr), nm))
        return nm

    def op(self, op, inputs, p=None, **attrs):
        out = self.name(p or op.lower())
        self.nodes.append(helper.make_node(op, inputs, [out], **attrs))
        return out

    def conv_raw(self, x, c1, c2, k, s=1, bias_init=None, w_scale=1.0):
        """A plain Conv2d with bias (the head's last 1x1 convolutions)."""
        fan_in = c1 * k * k
        w = self.rng.normal(0.0, w_scale / np.sqrt(fan_in), (c2, c1, k, k)).astype(np.float32)
        b = (bias_init if bias_init is not None
             else self.rng.normal(0.0, 0.1, c2)).astype(np.float32)
        return self.op("Conv", [x, self.const(w, "w"), self.const(b, "b")],
                       kernel_shape=[k, k], strides=[s, s], pads=[k // 2] * 4)

    def conv(self, x, c1, c2, k=1, s=1):
        """ultralytics Conv: Conv2d(bias=False) + BatchNorm2d + SiLU, BN folded."""
        fan_in = c1 * k * k
        w = self.rng.normal(0.0, np.sqrt(2.0 / fan_in), (c2, c1, k, k))
        gamma = self.rng.uniform(0.5, 1.0, c2)
        beta = self.rng.normal(0.0, 0.1, c2)
        mean = self.rng.normal(0.0, 0.1, c2)
        var = self.rng.uniform(0.5, 1.5, c2)
        scale = gamma / np.sqrt(var + 1e-3)
        wf = (w * scale[:, None, None, None]).astype(np.float32)
        bf = (beta - mean * scale).astype(np.float32)
        y = self.op("Conv", [x, self.const(wf, "w"), self.const(bf, "b")],
                    kernel_shape=[k, k], strides=[s, s], pads=[k // 2] * 4)
        sig = self.op("Sigmoid", [y])
        return self.op("Mul", [y, sig], "silu")

    def c2f(self, x, c1, c2, n, shortcut):
        c = int(c2 * 0.5)
        y = self.conv(x, c1, 2 * c, 1)
        a = self.name("split_a")
        b = self.name("split_b")
        self.nodes.append(helper.make_node(
            "Split", [y, self.const(np.array([c, c], np.int64), "split")], [a, b], axis=1))
        ys = [a, b]
        cur = b
        for _ in range(n):
            t = self.conv(cur, c, c, 3)
            t = self.conv(t, c, c, 3)
            cur = self.op("Add", [cur, t]) if shortcut else t
            ys.append(cur)
        cat = self.op("Concat", ys, axis=1)
        return self.conv(cat, (2 + n) * c, c2, 1)

    def sppf(self, x, c1, c2, k=5):
        c_ = c1 // 2
        x = self.conv(x, c1, c_, 1)
        y1 = self.op("MaxPool", [x], kernel_shape=[k, k], strides=[1, 1], pads=[k // 2] * 4)
        y2 = self.op("MaxPool", [y1], kernel_shape=[k, k], strides=[1, 1], pads=[k // 2] * 4)
        y3 = self.op("MaxPool", [y2], kernel_shape=[k, k], strides=[1, 1], pads=[k // 2] * 4)
        cat = self.op("Concat", [x, y1, y2, y3], axis=1)
        return self.conv(cat, 4 * c_, c2, 1)

    def upsample(self, x):
        scales = self.const(np.array([1.0, 1.0, 2.0, 2.0], np.float32), "scales")
        return self.op("Resize", [x, "", scales], mode="nearest",
                       coordinate_transformation_mode="asymmetric", nearest_mode="floor")


def ch(c, width):
    """Channel count scaled by `width` (relative to n), at least 2, even."""
    return max(2, int(round(c * width / 2)) * 2) if width < 1 else c


def build(size, width, nc, seed):
    """YOLOv8n at `width` times n's channels (1 = genuine n: 0.25 of YOLOv8's base)."""
    g = Graph(np.random.default_rng(seed))
    c = [ch(v, width) for v in (16, 32, 64, 128, 256)]
    # Backbone (depth 0.33: C2f repeats 1, 2, 2, 1).
    x = g.conv("images", 3, c[0], 3, 2)          # P1/2
    x = g.conv(x, c[0], c[1], 3, 2)              # P2/4
    x = g.c2f(x, c[1], c[1], 1, True)
    x = g.conv(x, c[1], c[2], 3, 2)              # P3/8
    p3 = g.c2f(x, c[2], c[2], 2, True)
    x = g.conv(p3, c[2], c[3], 3, 2)             # P4/16
    p4 = g.c2f(x, c[3], c[3], 2, True)
    x = g.conv(p4, c[3], c[4], 3, 2)             # P5/32
    x = g.c2f(x, c[4], c[4], 1, True)
    p5 = g.sppf(x, c[4], c[4], 5)
    # Neck.
    x = g.op("Concat", [g.upsample(p5), p4], axis=1)
    h12 = g.c2f(x, c[4] + c[3], c[3], 1, False)
    x = g.op("Concat", [g.upsample(h12), p3], axis=1)
    o3 = g.c2f(x, c[3] + c[2], c[2], 1, False)   # P3 out
    x = g.op("Concat", [g.conv(o3, c[2], c[2], 3, 2), h12], axis=1)
    o4 = g.c2f(x, c[2] + c[3], c[3], 1, False)   # P4 out
    x = g.op("Concat", [g.conv(o4, c[3], c[3], 3, 2), p5], axis=1)
    o5 = g.c2f(x, c[3] + c[4], c[4], 1, False)   # P5 out
    # Decoupled head: box branch c2, class branch c3 (ultralytics' formulas at n;
    # scaled with the width below n so that the small fixtures stay small).
    c2 = max(16, c[2] // 4, REG_MAX * 4)
    c3 = max(c[2], min(nc, 100))
    if width < 1:
        c2, c3 = ch(c2, width), ch(c3, width)
    flat = []
    anchors, strides = [], []
    for feat, cin, stride in ((o3, c[2], 8), (o4, c[3], 16), (o5, c[4], 32)):
        b = g.conv(g.conv(feat, cin, c2, 3), c2, c2, 3)
        b = g.conv_raw(b, c2, 4 * REG_MAX, 1, bias_init=np.ones(4 * REG_MAX))
        k = g.conv(g.conv(feat, cin, c3, 3), c3, c3, 3)
        # Class logits spread and biased so that about 1 % of the anchors pass 0.35 on
        # the deterministic input (ultralytics' trained init, log(5 / nc / (640 / s)^2),
        # would leave random weights with none).
        k = g.conv_raw(k, c3, nc, 1, bias_init=np.full(nc, CLASS_BIAS), w_scale=CLASS_W_SCALE)
        cat = g.op("Concat", [b, k], axis=1)
        shape = g.const(np.array([1, 4 * REG_MAX + nc, -1], np.int64), "shape")
        flat.append(g.op("Reshape", [cat, shape]))
        n = size // stride
        ys, xs = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5, indexing="ij")
        anchors.append(np.stack([xs.ravel(), ys.ravel()]))
        strides.append(np.full(n * n, stride))
    allx = g.op("Concat", flat, axis=2)
    na = sum(a.shape[1] for a in anchors)
    box = g.name("box")
    cls = g.name("cls")
    g.nodes.append(helper.make_node(
        "Split", [allx, g.const(np.array([4 * REG_MAX, nc], np.int64), "split")],
        [box, cls], axis=1))
    # DFL: softmax over the 16 bins, expectation by a 1x1 convolution with 0..15.
    t = g.op("Reshape", [box, g.const(np.array([1, 4, REG_MAX, na], np.int64), "shape")])
    t = g.op("Transpose", [t], perm=[0, 2, 1, 3])
    t = g.op("Softmax", [t], axis=1)
    dflw = np.arange(REG_MAX, dtype=np.float32).reshape(1, REG_MAX, 1, 1)
    t = g.op("Conv", [t, g.const(dflw, "dfl")], kernel_shape=[1, 1])
    dist = g.op("Reshape", [t, g.const(np.array([1, 4, na], np.int64), "shape")])
    lt = g.name("lt")
    rb = g.name("rb")
    g.nodes.append(helper.make_node(
        "Split", [dist, g.const(np.array([2, 2], np.int64), "split")], [lt, rb], axis=1))
    anc = g.const(np.concatenate(anchors, 1)[None].astype(np.float32), "anchors")
    x1y1 = g.op("Sub", [anc, lt])
    x2y2 = g.op("Add", [anc, rb])
    cxy = g.op("Div", [g.op("Add", [x1y1, x2y2]), g.const(np.float32(2.0), "two")])
    wh = g.op("Sub", [x2y2, x1y1])
    dbox = g.op("Concat", [cxy, wh], axis=1)
    st = g.const(np.concatenate(strides)[None, None].astype(np.float32), "strides")
    dbox = g.op("Mul", [dbox, st])
    y = g.op("Concat", [dbox, g.op("Sigmoid", [cls])], axis=1)
    g.nodes.append(helper.make_node("Identity", [y], ["output0"]))
    graph = helper.make_graph(
        g.nodes, "yolov8n",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + nc, na])],
        g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                              producer_name="hansel make_yolov8_fixture.py")
    model.ir_version = 8
    names = COCO if nc == 80 else [f"class{i}" for i in range(nc)]
    meta = {
        "description": f"YOLOv8n architecture, width {width} of n, seeded random weights "
                       f"(seed {seed}): detects nothing real",
        "author": "hansel scripts/make_yolov8_fixture.py",
        "task": "detect", "batch": "1", "stride": "32",
        "imgsz": f"[{size}, {size}]",
        "names": "{" + ", ".join(f"{i}: {n!r}" for i, n in enumerate(names)) + "}",
    }
    for k, v in meta.items():
        p = model.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(model)
    return model


def bad_output_model():
    """A tiny valid model whose output (1 x 10 x 7) is no YOLOv8 output for 64 x 64."""
    g = Graph(np.random.default_rng(7))
    x = g.op("GlobalAveragePool", ["images"])                  # 1 x 3 x 1 x 1
    x = g.op("Reshape", [x, g.const(np.array([1, 3], np.int64), "shape")])
    w = g.const(np.random.default_rng(7).normal(size=(3, 70)).astype(np.float32), "w")
    x = g.op("MatMul", [x, w])
    x = g.op("Reshape", [x, g.const(np.array([1, 10, 7], np.int64), "shape")])
    g.nodes.append(helper.make_node("Identity", [x], ["output0"]))
    graph = helper.make_graph(
        g.nodes, "bad",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 10, 7])],
        g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def det_input(size):
    """The deterministic input (see the module doc; the Rust tests make the same)."""
    y, x = np.meshgrid(np.arange(size, dtype=np.int64), np.arange(size, dtype=np.int64),
                       indexing="ij")
    chans = [((x * 7 + y * 13 + c * 61 + ((x * y) % 97)) % 256) for c in range(3)]
    v = np.stack(chans)[None].astype(np.float32)
    return v / np.float32(255.0)


def decode_nms(out, conf=0.35, iou_thresh=0.45):
    """The reference decoding: ultralytics' rule (best class > conf), class-aware
    greedy NMS (suppress IoU > iou_thresh), highest score first."""
    p = out[0]
    scores = p[4:].max(0)
    cls = p[4:].argmax(0)
    keep = np.nonzero(scores > conf)[0]
    cx, cy, w, h = p[0, keep], p[1, keep], p[2, keep], p[3, keep]
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
    order = sorted(range(len(keep)), key=lambda i: -float(scores[keep[i]]))
    chosen = []
    for i in order:
        ok = True
        for j in chosen:
            if cls[keep[i]] != cls[keep[j]]:
                continue
            a, b = boxes[i], boxes[j]
            iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
            ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
            inter = iw * ih
            union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
            if union > 0 and inter / union > iou_thresh:
                ok = False
                break
        if ok:
            chosen.append(i)
    return [[int(cls[keep[i]]), float(scores[keep[i]])] + [float(v) for v in boxes[i]]
            for i in chosen]


def reference(path, size, count=4096):
    """onnxruntime's output on det_input: `count` entries at a fixed stride + stats."""
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    out = sess.run(None, {"images": det_input(size)})[0]
    flat = out.ravel()
    step = max(1, flat.size // count)
    idx = np.arange(0, flat.size, step)[:count]
    nc = out.shape[1] - 4
    return {
        "model": os.path.basename(path),
        "input": "v = (x*7 + y*13 + c*61 + ((x*y) % 97)) % 256; float32(v) / 255",
        "onnxruntime": ort.__version__,
        "shape": list(out.shape),
        "indices": idx.tolist(),
        "values": [float(v) for v in flat[idx]],
        "box_mean": float(out[0, :4].mean(dtype=np.float64)),
        "class_mean": float(out[0, 4:].mean(dtype=np.float64)),
        "max_class_score": float(out[0, 4:].max()),
        "anchors_over_0.35": int((out[0, 4:].max(0) > 0.35).sum()),
        "classes": nc,
        # [class_id, score, x0, y0, x1, y1] in input pixels, conf 0.35, NMS 0.45.
        "detections": decode_nms(out),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true",
                    help="write the n-width models (3.2 M parameters) for benchmarks")
    ap.add_argument("--width", type=float, default=None,
                    help="width relative to YOLOv8n (default 1/8, or 1 with --full)")
    ap.add_argument("--out", default=None,
                    help="output folder (default crates/hansel-detect/fixtures, or "
                         "target/yolo with --full)")
    ap.add_argument("--seed", type=int, default=8)
    a = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    width = a.width if a.width is not None else (1.0 if a.full else 0.125)
    out = a.out or os.path.join(root, "target/yolo" if a.full else
                                "crates/hansel-detect/fixtures")
    os.makedirs(out, exist_ok=True)
    for size in (640, 320):
        m = build(size, width, 80, a.seed)
        stem = f"yolov8n-random-{size}" if a.full else f"yolov8-w8-{size}"
        path = os.path.join(out, stem + ".onnx")
        onnx.save(m, path)
        params = sum(int(np.prod(t.dims)) for t in m.graph.initializer)
        print(f"{path}: {os.path.getsize(path)} bytes, {params} parameters", file=sys.stderr)
        if not a.full:
            if ort is None:
                sys.exit("onnxruntime is needed for the reference outputs")
            ref = reference(path, size)
            with open(os.path.join(out, stem + ".ref.json"), "w") as f:
                json.dump(ref, f, separators=(",", ":"))
            print(f"  reference: shape {ref['shape']}, max class score "
                  f"{ref['max_class_score']:.3f}, {ref['anchors_over_0.35']} anchors over "
                  "0.35", file=sys.stderr)
    if not a.full:
        path = os.path.join(out, "bad-output.onnx")
        onnx.save(bad_output_model(), path)
        print(f"{path}: {os.path.getsize(path)} bytes", file=sys.stderr)


if __name__ == "__main__":
    main()
