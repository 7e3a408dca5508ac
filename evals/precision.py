"""The floating-point type a model computes in, and how it generates on this device.

`auto` on a GPU is the checkpoint's own type. On a CPU it is bfloat16 where the processor
computes bfloat16 natively (x86 AVX512-BF16 or AMX, Arm BF16) and the model is wide enough for
its matrix products to dominate, else float32: SmolLM2-135M (hidden size 576) decodes a
batch of 16 in 52-61 ms a step in bfloat16 against 103-132 ms in float32, while the embedded
default (hidden size 128) takes 10.1 ms in bfloat16 against 9.9 ms in float32.
Training keeps trainable weights and optimizer state in float32 (mixed precision).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

Dtype = Literal["auto", "float32", "bfloat16", "float16"]
DTYPES: tuple[str, ...] = get_args(Dtype)
CPU_BF16_FLAGS = ("avx512_bf16", "amx_bf16", "bf16")  # /proc/cpuinfo: x86 flags, Arm Features
BF16_MIN_HIDDEN = 512  # narrower models are per-operator overhead, not arithmetic, on a CPU
CPUINFO = Path("/proc/cpuinfo")
DTYPE_HELP = (
    f"auto: bfloat16 on a CPU that computes it natively for a model of hidden size "
    f"{BF16_MIN_HIDDEN}+, else float32; on a GPU the checkpoint's own"
)


def cpu_flags(cpuinfo: Path = CPUINFO) -> set[str]:
    """The processor's feature flags (x86 `flags`, Arm `Features`); empty where unreadable."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return set()
    flags: set[str] = set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("flags", "Features"):
            flags.update(value.split())
    return flags


def cpu_bf16(flags: set[str] | None = None) -> str | None:
    """The flag by which this CPU computes bfloat16 natively, or None."""
    flags = cpu_flags() if flags is None else flags
    return next((f for f in CPU_BF16_FLAGS if f in flags), None)


@dataclass(frozen=True)
class Precision:
    dtype: str  # float32, bfloat16, float16, or auto (a GPU: the checkpoint's type)
    why: str


def torch_dtype(name: str) -> Any:
    """The `dtype` argument of `from_pretrained` for a dtype name (`auto` passes through)."""
    import torch

    return "auto" if name == "auto" else getattr(torch, name)


def hidden_size(config: Any) -> int:
    text = getattr(config, "text_config", None) or config
    return int(getattr(text, "hidden_size", 0) or 0)


def choose(requested: str, device: str, width: int, flags: set[str] | None = None) -> Precision:
    """What `requested` (one of DTYPES) means for a model of hidden size `width` on `device`."""
    if requested not in DTYPES:
        raise ValueError(f"dtype {requested!r}: choose from {', '.join(DTYPES)}")
    if requested != "auto":
        return Precision(requested, "as requested")
    if device != "cpu":
        return Precision("auto", f"auto on {device}: the checkpoint's own type")
    flag = cpu_bf16(flags)
    if flag is None:
        return Precision("float32", "auto: this CPU has no native bfloat16")
    if width < BF16_MIN_HIDDEN:
        return Precision(
            "float32", f"auto: hidden size {width} < {BF16_MIN_HIDDEN}, float32 is faster"
        )
    return Precision("bfloat16", f"auto: the CPU computes bfloat16 natively ({flag})")


def generation_options(device: str, dtype: str) -> dict[str, Any]:
    """`generate` settings: bfloat16 on a CPU with a static KV cache (preallocated, it takes
    a SmolLM2 decode step at batch 16 from 126 ms to 52 ms; float32 is left as it was)."""
    return {"cache_implementation": "static"} if (device, dtype) == ("cpu", "bfloat16") else {}
