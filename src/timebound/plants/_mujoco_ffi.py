"""MuJoCo's ``mj_forward`` as an XLA FFI call: the MuJoCo plant's dynamics at C speed inside the JAX tick.

:class:`~timebound.plants.mujoco.MujocoPlant` evaluates ``qacc`` at each integrator stage. Through
``jax.pure_callback`` each call crosses into Python (about 0.1-2 ms on a loaded 2-core machine);
through this handler XLA calls ``mj_forward`` of ``libmujoco`` (from the ``mujoco-core`` wheel)
directly on its own thread, a few microseconds per call. The handler writes the run-time
parameters (armature, damping, frictionloss, torque limits, payload, table, contact softness)
into the ``mjModel``, the state and inputs into the ``mjData``, calls ``mj_forward`` and returns
``(qacc, qfrc_constraint, actuator_force)`` and the number of new MuJoCo warnings. A C++
mutex serialises the calls (one ``mjData`` per model). The same work is exported as the plain C
function ``tb_mj_forward_c`` (:data:`C_ENTRY`), which the generated C of the native backend
calls (``sim/jaxpr_to_c.py`` translates the FFI call into it; ``sim/_mujoco_native.py`` links
this library).

The library is compiled once with the C++ compiler (``$CXX`` or ``c++``) against the XLA FFI
headers of the installed jaxlib and MuJoCo's headers, and kept in ``$TIMEBOUND_CACHE/mujoco``
(default ``~/.cache/timebound/mujoco``) under a name that hashes the source, the compiler and
both versions; written atomically. :class:`MujocoFfi` holds the loaded library: build one and
pass it around (nothing is registered on import).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["MujocoFfi", "FFI_TARGET", "C_ENTRY", "C_ATTRIBUTES", "HANDLER_SOURCE", "ffi_cache_dir"]

FFI_TARGET = "timebound_mj_forward"
#: the plain C function of the same library, and the order of its leading integer arguments
C_ENTRY = "tb_mj_forward_c"
C_ATTRIBUTES = ("model", "data", "payload_body", "table_body", "table_geom", "ee_geom")

HANDLER_SOURCE = r'''#include <cmath>
#include <cstdint>
#include <mutex>
#include <mujoco/mujoco.h>
#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

static std::mutex tb_lock;

/* The plain C entry point: the same call for the generated C of the native backend
   (sim/jaxpr_to_c.py translates the ffi_call of this target into a call of it). */
extern "C" void tb_mj_forward_c(int64_t model_addr, int64_t data_addr, int64_t payload_body, int64_t table_body,
                                int64_t table_geom, int64_t ee_geom, const double* x, const double* u,
                                const double* w, const double* armature, const double* damping,
                                const double* frictionloss, const double* torque_limit, const double* payload_mass,
                                const double* payload_com, const double* table_height,
                                const double* contact_timeconst, double* out, double* warnings) {
  mjModel* m = reinterpret_cast<mjModel*>(model_addr);
  mjData* d = reinterpret_cast<mjData*>(data_addr);
  const int nv = m->nv, nu = m->nu;
  std::lock_guard<std::mutex> guard(tb_lock);
  for (int i = 0; i < nv; ++i) {
    m->dof_armature[i] = armature[i];
    m->dof_damping[i] = damping[i];
    m->dof_frictionloss[i] = frictionloss[i];
    d->qpos[i] = x[i];
    d->qvel[i] = x[nv + i];
    d->qfrc_applied[i] = w[i];
  }
  for (int i = 0; i < nu; ++i) {
    double lim = torque_limit[i];
    int finite = std::isfinite(lim);
    m->actuator_ctrllimited[i] = finite;
    m->actuator_ctrlrange[2 * i] = finite ? -lim : 0.0;
    m->actuator_ctrlrange[2 * i + 1] = finite ? lim : 0.0;
    d->ctrl[i] = u[i];
  }
  if (payload_body >= 0) {
    m->body_mass[payload_body] = payload_mass[0];
    for (int k = 0; k < 3; ++k) m->body_ipos[3 * payload_body + k] = payload_com[k];
  }
  if (table_body >= 0) {
    m->body_pos[3 * table_body + 2] = table_height[0];
    d->mocap_pos[2] = table_height[0];
    m->geom_solref[mjNREF * table_geom] = contact_timeconst[0];
    m->geom_solref[mjNREF * ee_geom] = contact_timeconst[0];
  }
  int before = 0, after = 0;
  for (int i = 0; i < mjNWARNING; ++i) before += d->warning[i].number;
  mj_forward(m, d);
  for (int i = 0; i < mjNWARNING; ++i) after += d->warning[i].number;
  for (int i = 0; i < nv; ++i) {
    out[i] = d->qacc[i];
    out[nv + i] = d->qfrc_constraint[i];
  }
  for (int i = 0; i < nu; ++i) out[2 * nv + i] = d->actuator_force[i];
  warnings[0] = (double)(after - before);
}

static ffi::Error TbMjForward(int64_t model_addr, int64_t data_addr, int64_t payload_body, int64_t table_body,
                              int64_t table_geom, int64_t ee_geom,
                              ffi::Buffer<ffi::F64> x, ffi::Buffer<ffi::F64> u, ffi::Buffer<ffi::F64> w,
                              ffi::Buffer<ffi::F64> armature, ffi::Buffer<ffi::F64> damping,
                              ffi::Buffer<ffi::F64> frictionloss, ffi::Buffer<ffi::F64> torque_limit,
                              ffi::Buffer<ffi::F64> payload_mass, ffi::Buffer<ffi::F64> payload_com,
                              ffi::Buffer<ffi::F64> table_height, ffi::Buffer<ffi::F64> contact_timeconst,
                              ffi::ResultBuffer<ffi::F64> out, ffi::ResultBuffer<ffi::F64> warnings) {
  mjModel* m = reinterpret_cast<mjModel*>(model_addr);
  if ((int64_t)x.element_count() != 2 * m->nv || (int64_t)u.element_count() != m->nu) {
    return ffi::Error::InvalidArgument("tb_mj_forward: state or input size does not match the model");
  }
  tb_mj_forward_c(model_addr, data_addr, payload_body, table_body, table_geom, ee_geom, x.typed_data(),
                  u.typed_data(), w.typed_data(), armature.typed_data(), damping.typed_data(),
                  frictionloss.typed_data(), torque_limit.typed_data(), payload_mass.typed_data(),
                  payload_com.typed_data(), table_height.typed_data(), contact_timeconst.typed_data(),
                  out->typed_data(), warnings->typed_data());
  return ffi::Error::Success();
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(tb_mj_forward, TbMjForward,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("model")
                                  .Attr<int64_t>("data")
                                  .Attr<int64_t>("payload_body")
                                  .Attr<int64_t>("table_body")
                                  .Attr<int64_t>("table_geom")
                                  .Attr<int64_t>("ee_geom")
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());
'''


def ffi_cache_dir() -> Path:
    """``$TIMEBOUND_CACHE/mujoco``, or ``~/.cache/timebound/mujoco``."""
    env = os.environ.get("TIMEBOUND_CACHE")
    return (Path(env) if env else Path.home() / ".cache" / "timebound") / "mujoco"


class MujocoFfi:
    """The compiled handler library, loaded and registered as the XLA FFI target :data:`FFI_TARGET`.

    Raises ``RuntimeError`` (with the compiler's first error line) if there is no C++ compiler or
    the build fails; :class:`~timebound.plants.mujoco.MujocoModel` then uses ``jax.pure_callback``.
    """

    def __init__(self, cache: Path | None = None):
        import jax
        import jax.ffi
        import jaxlib
        import mujoco

        cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
        if not cxx:
            raise RuntimeError("no C++ compiler on PATH ($CXX, c++ or g++)")
        mj_dir = Path(mujoco.__file__).parent
        libs = sorted(mj_dir.glob("libmujoco.so*"))
        if not libs:
            raise RuntimeError(f"the mujoco wheel at {mj_dir} ships no libmujoco.so")
        key = hashlib.sha256(repr((HANDLER_SOURCE, cxx, mujoco.__version__, jaxlib.__version__, str(libs[0]))).encode()).hexdigest()[:20]
        folder = cache or ffi_cache_dir()
        path = folder / f"tb_mujoco_ffi_{key}.so"
        if not path.is_file():
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                source = Path(tmp) / "tb_mujoco_ffi.cc"
                source.write_text(HANDLER_SOURCE)
                built = Path(tmp) / path.name
                cmd = [cxx, "-O2", "-std=c++17", "-shared", "-fPIC", "-w", f"-I{jax.ffi.include_dir()}", f"-I{mj_dir / 'include'}",
                       str(source), "-o", str(built), str(libs[0]), f"-Wl,-rpath,{mj_dir}"]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    first = (proc.stderr.strip().splitlines() or ["(no message)"])[0]
                    raise RuntimeError(f"the MuJoCo FFI handler did not compile: {first}")
                os.replace(built, path)
        self.path = path
        self.mujoco_dir = mj_dir
        self.library = ctypes.cdll.LoadLibrary(str(path))
        jax.ffi.register_ffi_target(FFI_TARGET, jax.ffi.pycapsule(self.library.tb_mj_forward), platform="cpu")
