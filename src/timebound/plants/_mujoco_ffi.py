"""MuJoCo's ``mj_forward`` as an XLA FFI call: the MuJoCo plant's dynamics at C speed inside the JAX tick.

:class:`~timebound.plants.mujoco.MujocoPlant` evaluates ``qacc`` at each integrator stage. Through
``jax.pure_callback`` each call crosses into Python (about 0.1-2 ms on a loaded 2-core machine);
through this handler XLA calls ``mj_forward`` of ``libmujoco`` (from the ``mujoco-core`` wheel)
directly on its own thread, a few microseconds per call. The handler writes the run-time
parameters (armature, damping, frictionloss, torque limits, payload, table, contact softness)
into the ``mjModel``, the state and inputs into the ``mjData``, calls ``mj_forward`` and returns
``(qacc, qfrc_constraint, actuator_force)`` and the number of new MuJoCo warnings. A C++
mutex serialises the calls (one ``mjData`` per model).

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

__all__ = ["MujocoFfi", "FFI_TARGET", "HANDLER_SOURCE", "ffi_cache_dir"]

FFI_TARGET = "timebound_mj_forward"

HANDLER_SOURCE = r'''#include <cmath>
#include <cstdint>
#include <mutex>
#include <mujoco/mujoco.h>
#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

static std::mutex tb_lock;

static ffi::Error TbMjForward(int64_t model_addr, int64_t data_addr, int64_t payload_body, int64_t table_body,
                              int64_t table_geom, int64_t ee_geom,
                              ffi::Buffer<ffi::F64> x, ffi::Buffer<ffi::F64> u, ffi::Buffer<ffi::F64> w,
                              ffi::Buffer<ffi::F64> armature, ffi::Buffer<ffi::F64> damping,
                              ffi::Buffer<ffi::F64> frictionloss, ffi::Buffer<ffi::F64> torque_limit,
                              ffi::Buffer<ffi::F64> payload_mass, ffi::Buffer<ffi::F64> payload_com,
                              ffi::Buffer<ffi::F64> table_height, ffi::Buffer<ffi::F64> contact_timeconst,
                              ffi::ResultBuffer<ffi::F64> out, ffi::ResultBuffer<ffi::F64> warnings) {
  mjModel* m = reinterpret_cast<mjModel*>(model_addr);
  mjData* d = reinterpret_cast<mjData*>(data_addr);
  const int nv = m->nv, nu = m->nu;
  if ((int64_t)x.element_count() != 2 * nv || (int64_t)u.element_count() != nu) {
    return ffi::Error::InvalidArgument("tb_mj_forward: state or input size does not match the model");
  }
  std::lock_guard<std::mutex> guard(tb_lock);
  const double* xs = x.typed_data();
  for (int i = 0; i < nv; ++i) {
    m->dof_armature[i] = armature.typed_data()[i];
    m->dof_damping[i] = damping.typed_data()[i];
    m->dof_frictionloss[i] = frictionloss.typed_data()[i];
    d->qpos[i] = xs[i];
    d->qvel[i] = xs[nv + i];
    d->qfrc_applied[i] = w.typed_data()[i];
  }
  for (int i = 0; i < nu; ++i) {
    double lim = torque_limit.typed_data()[i];
    int finite = std::isfinite(lim);
    m->actuator_ctrllimited[i] = finite;
    m->actuator_ctrlrange[2 * i] = finite ? -lim : 0.0;
    m->actuator_ctrlrange[2 * i + 1] = finite ? lim : 0.0;
    d->ctrl[i] = u.typed_data()[i];
  }
  if (payload_body >= 0) {
    m->body_mass[payload_body] = payload_mass.typed_data()[0];
    for (int k = 0; k < 3; ++k) m->body_ipos[3 * payload_body + k] = payload_com.typed_data()[k];
  }
  if (table_body >= 0) {
    double h = table_height.typed_data()[0], tc = contact_timeconst.typed_data()[0];
    m->body_pos[3 * table_body + 2] = h;
    d->mocap_pos[2] = h;
    m->geom_solref[mjNREF * table_geom] = tc;
    m->geom_solref[mjNREF * ee_geom] = tc;
  }
  int before = 0, after = 0;
  for (int i = 0; i < mjNWARNING; ++i) before += d->warning[i].number;
  mj_forward(m, d);
  for (int i = 0; i < mjNWARNING; ++i) after += d->warning[i].number;
  double* o = out->typed_data();
  for (int i = 0; i < nv; ++i) {
    o[i] = d->qacc[i];
    o[nv + i] = d->qfrc_constraint[i];
  }
  for (int i = 0; i < nu; ++i) o[2 * nv + i] = d->actuator_force[i];
  warnings->typed_data()[0] = (double)(after - before);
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
        self.library = ctypes.cdll.LoadLibrary(str(path))
        jax.ffi.register_ffi_target(FFI_TARGET, jax.ffi.pycapsule(self.library.tb_mj_forward), platform="cpu")
