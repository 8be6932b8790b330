"""Whether bf16 is native where a run trains: on a CPU without AVX512-BF16 or AMX (AVX2 only, as the 2-core CI
machines), oneDNN emulates bf16 and ``precision=bf16`` is far slower than fp32, so a run says so when it starts."""

import torch

# Measured side by side on a 2-core AVX2 CPU: one DrQ-v2 update at batch 256 on pixels (docs/speed.md).
EMULATED_SLOWDOWN = "about 14 times slower than fp32 (13.1 s against 0.96 s per DrQ-v2 update, side by side)"


def cpu_has_native_bf16():
    """AVX512-BF16 or AMX: the instructions oneDNN's bf16 kernels need to beat fp32."""
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def bf16_warning(precision, device):
    """One sentence when ``precision=bf16`` will run emulated on this CPU, else None."""
    if precision != "bf16" or torch.device(device).type != "cpu" or cpu_has_native_bf16():
        return None
    capability = torch.backends.cpu.get_cpu_capability()
    return (f"precision=bf16 on this CPU ({capability}, no native bf16) is {EMULATED_SLOWDOWN}: pass "
            "precision=fp32 here, and keep bf16 for GPUs and CPUs with AVX512-BF16 or AMX")
