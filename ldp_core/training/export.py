"""Export a torch module to a self-describing ONNX model file (``.onnx`` + ``.json``).

The sidecar format is defined (and read back) by ``ldp_core.runtime.model_files``.
Every input and output gets a dynamic first axis named ``"batch"``; weights are float32.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

import torch

from ..runtime.model_files import tensor_spec, write_sidecar

OPSET = 17


def export_onnx(
    module: torch.nn.Module,
    inputs: Mapping[str, torch.Tensor],
    output_names: list[str],
    path: Path,
    meta: dict,
) -> Path:
    """Export ``module`` to ``path`` (``.onnx``) and write its sidecar (``.json`` beside it).

    inputs: ``{name: example tensor (batch, ...)}`` in the order of ``module.forward``'s
    positional arguments; output_names: names of the forward's outputs (a tensor or a
    tuple of tensors); meta: JSON-serialisable facts stored in the sidecar (normalisation
    statistics, training config, data hash, ...). Returns the ``.onnx`` path.
    """
    path = Path(path).with_suffix(".onnx")
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(inputs)
    args = tuple(inputs[n].detach().to(torch.float32) for n in names)
    module = module.float()
    was_training = module.training
    module.eval()
    with torch.no_grad():
        outs = module(*args)
    outs = (outs,) if isinstance(outs, torch.Tensor) else tuple(outs)
    if len(outs) != len(output_names):
        raise ValueError(f"module returns {len(outs)} outputs, {len(output_names)} names given")
    axes = {n: {0: "batch"} for n in [*names, *output_names]}
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of torch.export (needs onnxscript,
        # not a dependency); it is the one that exports these plain MLPs reliably.
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            args,
            str(path),
            input_names=names,
            output_names=list(output_names),
            opset_version=OPSET,
            dynamo=False,
            dynamic_axes=axes,
            do_constant_folding=True,
            external_data=False,
        )
    module.train(was_training)
    write_sidecar(
        path,
        [tensor_spec(n, a.shape) for n, a in zip(names, args, strict=True)],
        [tensor_spec(n, o.shape) for n, o in zip(output_names, outs, strict=True)],
        meta,
        producer=f"torch {torch.__version__} onnx opset {OPSET}",
    )
    return path
