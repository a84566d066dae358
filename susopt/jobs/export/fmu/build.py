"""Sources, portable binary and zip archive of an FMU.

A :class:`FMUSpec` describes one FMU: its variables (and where each lives in
the C state), the CasADi Functions its C calls, the sizes and start values
of its C tables and which C template implements it (``c/plant.c``,
``c/law.c`` or ``c/mpc.c``, all on ``c/fmu_common.h``). :func:`build` writes
``sources/`` (the template, the generated ``variables.h`` and
``susopt_fns.c``, the FMI 2.0 headers and any extra sources), compiles
``binaries/<platform>/NAME.<so|dylib>`` with :data:`CFLAGS` (portable: no
``-march=native``) and returns the ``.fmu`` archive as bytes. Only a C
compiler is needed.
"""

from __future__ import annotations

import hashlib
import io
import platform
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable

import casadi as ca

from ....errors import ConfigError
from ....output.names import shell_command
from .description import Variable, model_description

CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off")
"""Build flags of the FMU binary: optimised but portable (no ``-march=native``:
the binary runs on any processor of its platform), only the FMI functions
exported, no fused multiply-add contraction (IEEE results equal to susopt's)."""

FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
"""The FMI 2.0.1 headers (2-clause BSD, Modelica Association), shipped in ``sources/``."""

SETTABLE = {("parameter", "fixed"): 1, ("parameter", "tunable"): 2, ("input", "continuous"): 2}
"""(causality, variability) -> the C table's code: 1 before initialization only, 2 at any time."""

_NAMESPACE = uuid.UUID("6f5c0e0a-8a8e-4c55-9f1e-6b6e2d1b9a21")


@dataclass
class FMUSpec:
    """One FMU to build (see module doc). ``codes[i]``: (kind code, index) of
    ``variables[i]`` for the template's ``VAR_KIND``/``VAR_INDEX`` tables;
    ``defines``: numbers of ``variables.h``; ``arrays``: name -> (C type,
    values) of its constant tables; ``extra``: writes more sources into a
    folder and returns their C file names (the MPC's OSQP solver)."""

    name: str
    description: str
    template: str
    variables: list[Variable]
    codes: list[tuple[int, int]]
    functions: list[ca.Function]
    defines: dict[str, float]
    arrays: dict[str, tuple[str, list]]
    experiment: dict[str, float]
    cosimulation: dict[str, str]
    extra: Callable[[Path], list[str]] | None = None

    def frame(self):
        """The variable table (pandas DataFrame): name, causality, variability, unit, start, description."""
        import pandas as pd
        return pd.DataFrame([{"name": v.name, "causality": v.causality, "variability": v.variability,
                              "unit": v.unit, "start": v.start, "description": v.description}
                             for v in self.variables])


def platform_folder() -> tuple[str, str]:
    """(FMI 2.0 platform folder, shared-library suffix) of this machine."""
    system, machine = platform.system(), platform.machine().lower()
    if system == "Linux" and machine in ("x86_64", "amd64"):
        return "linux64", ".so"
    if system == "Linux" and machine in ("i386", "i686"):
        return "linux32", ".so"
    if system == "Darwin":
        return "darwin64", ".dylib"
    raise ValueError(f"FMI 2.0 names no binary folder for {system} on {machine}")


def _number(value: float) -> str:
    value = float(value)
    if value == float("inf"):
        return "INFINITY"
    if value == float("-inf"):
        return "-INFINITY"
    return repr(value)


def _array(ctype: str, name: str, values: list) -> str:
    values = list(values) or [0]  # C has no empty arrays: a dummy element
    text = ", ".join(_number(v) if ctype == "double" else str(int(v)) for v in values)
    return f"static const {ctype} {name}[{len(values)}] = {{{text}}};"


def c_string(text: str) -> str:
    """``text`` as a C string literal: printable ASCII as it is (quote and
    backslash escaped), every other byte of its UTF-8 as an octal escape."""
    out = []
    for byte in text.encode("utf-8"):
        ch = chr(byte)
        out.append("\\" + ch if ch in '"\\' else ch if 32 <= byte < 127 and ch != "?" else f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def variables_header(spec: FMUSpec, guid: str) -> str:
    """``variables.h``: GUID, sizes, the value-reference tables and start values."""
    v = spec.variables
    lines = [f"/* The variables of the FMU {spec.name}, written by susopt export --fmu (do not edit). */",
             "#ifndef SUSOPT_VARIABLES_H", "#define SUSOPT_VARIABLES_H", "#include <math.h>",
             f'#define FMU_GUID "{guid}"', f"#define N_VARS {len(v)}"]
    lines += [f"#define {key} {_number(value) if isinstance(value, float) else int(value)}"
              for key, value in spec.defines.items()]
    names = ", ".join(c_string(x.name) for x in v)
    lines.append(f"static const char* const VAR_NAME[N_VARS] = {{{names}}};")
    lines.append(_array("int", "VAR_KIND", [c[0] for c in spec.codes]))
    lines.append(_array("int", "VAR_INDEX", [c[1] for c in spec.codes]))
    lines.append(_array("int", "VAR_SETTABLE", [SETTABLE.get((x.causality, x.variability), 0) for x in v]))
    lines.append(_array("double", "VAR_MIN", [-float("inf") if x.minimum is None else x.minimum for x in v]))
    lines.append(_array("double", "VAR_MAX", [float("inf") if x.maximum is None else x.maximum for x in v]))
    lines.append(_array("int", "VAR_STRICT", [int(x.strict) for x in v]))
    lines += [_array(ctype, key, values) for key, (ctype, values) in spec.arrays.items()]
    return "\n".join(lines + ["#endif", ""])


def work_sizes(functions: list[ca.Function]) -> dict[str, int]:
    """The CasADi work-array sizes that serve every function (at least 1 each)."""
    return {"SZ_ARG": max([f.sz_arg() for f in functions] + [1]), "SZ_RES": max([f.sz_res() for f in functions] + [1]),
            "SZ_IW": max([f.sz_iw() for f in functions] + [1]), "SZ_W": max([f.sz_w() for f in functions] + [1])}


def write_sources(spec: FMUSpec, folder: Path, guid: str) -> list[str]:
    """Write every source of ``spec`` into ``folder``; returns the C files to compile."""
    package = resources.files(__package__)
    for header in FMI_HEADERS:
        (folder / header).write_bytes(package.joinpath("include", header).read_bytes())
    for header in ("fmu_common.h", "sampled.h")[:1 if spec.template == "plant" else 2]:
        (folder / header).write_bytes(package.joinpath("c", header).read_bytes())
    (folder / f"{spec.template}.c").write_bytes(package.joinpath("c", f"{spec.template}.c").read_bytes())
    gen = ca.CodeGenerator("susopt_fns.c", {"with_header": True, "with_export": False})
    for f in spec.functions:
        gen.add(f)
    gen.generate(str(folder) + "/")
    files = [f"{spec.template}.c", "susopt_fns.c"] + (spec.extra(folder) if spec.extra else [])
    (folder / "variables.h").write_text(variables_header(spec, guid))
    from ..templates import TARGET_FLAGS
    targets = "\n".join(f"- {what}: `{flags}`" for what, flags in TARGET_FLAGS.items() if flags != "-march=native")
    command = shell_command("cc", *CFLAGS, "-I.", *files, "-o", spec.name + platform_folder()[1], "-lm")
    (folder / "README.md").write_text(README.format(name=spec.name, command=command, targets=targets))
    return files


def _compile(folder: Path, files: list[str], target: Path, path) -> None:
    from ....sim.compile import compiler
    cc = compiler()
    if cc is None:
        raise ConfigError(path, "", "exporting an FMU needs a C compiler (gcc or clang; or set $CC)")
    result = subprocess.run([cc, *CFLAGS, "-I.", *files, "-o", str(target), "-lm"], cwd=folder,
                            capture_output=True, text=True)
    if result.returncode != 0:
        lines = [l for l in result.stderr.splitlines() if "error" in l] or result.stderr.splitlines() or [""]
        raise ConfigError(path, "", f"compiling the FMU {target.stem} failed: {lines[0]}")


def build(spec: FMUSpec, path="<config>") -> bytes:
    """The ``.fmu`` archive of ``spec`` (bytes); ``path`` names the config in errors."""
    try:
        folder_name, suffix = platform_folder()
    except ValueError as exc:
        raise ConfigError(path, "", f"cannot build an FMU binary here: {exc}") from None
    with tempfile.TemporaryDirectory() as tmp:
        sources = Path(tmp, "sources")
        sources.mkdir()
        files = write_sources(spec, sources, "{00000000-0000-0000-0000-000000000000}")
        digest = hashlib.sha256()
        for item in sorted(sources.iterdir()):
            digest.update(item.name.encode() + item.read_bytes())
        draft = model_description(spec.name, spec.description, "", spec.variables, spec.cosimulation,
                                  spec.experiment, files)
        digest.update(draft.encode())
        guid = "{" + str(uuid.uuid5(_NAMESPACE, digest.hexdigest())) + "}"
        (sources / "variables.h").write_text(variables_header(spec, guid))
        binary = Path(tmp, "binaries", folder_name, spec.name + suffix)
        binary.parent.mkdir(parents=True)
        _compile(sources, files, binary, path)
        xml = model_description(spec.name, spec.description, guid, spec.variables, spec.cosimulation,
                                spec.experiment, files)
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("modelDescription.xml", xml)
            archive.write(binary, f"binaries/{folder_name}/{binary.name}")
            for item in sorted(sources.iterdir()):
                archive.write(item, f"sources/{item.name}")
    return buffer.getvalue()


README = """# Sources of the FMU `{name}`

Written by `susopt export --fmu`: everything needed to rebuild the binary of
`binaries/<platform>/` on another platform. Dependency-free C99; the FMI 2.0.1
headers are included.

Build (in this folder):

    {command}

The flags are portable: no `-march=native`, so the binary runs on any processor
of its platform. For a target board add its processor flags and build with its
compiler (e.g. `aarch64-linux-gnu-gcc`):

{targets}

Keep `-ffp-contract=off` (no fused multiply-add): the results then equal
susopt's. The binary exports only the FMI functions.
"""
