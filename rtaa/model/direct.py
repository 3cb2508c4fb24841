"""The thin call path: a compiled Function's entry point called from a tiny CPython extension.

Through `casadi.Function.buffer()` every evaluation passes CasADi's call
machinery (the SWIG wrapper, `FunctionBuffer`, the external Function's checks
and memory checkout); inside an episode, after a period of simulation, its code
is cold and that alone costs more than 10 µs of a decision. The extension
(`entry_source`) is appended to the Function's generated C and built by the
same compiler step (`rtaa.model.codegen.compile_library`): the one library is
both CasADi's external Function and a Python module whose `Bound` holds the
input and output buffers (the buffer protocol, checked once against the
Function's own sparsity; writable float64, inputs too) and whose ``evaluate()``
calls the generated entry point with them (``METH_NOARGS``) and returns the
values of the outputs it was asked for as a tuple of floats, so the caller makes
no numpy call to read them; ``put(i, values)`` (``METH_FASTCALL``) writes a
tuple of floats into input i without numpy's conversion of a sequence.
``call(values, table)`` is a decision's whole call: it puts the head values,
copies a (rows, n) float64 table into the first n columns of the table input
(the Bound's `fill` column in the others) and evaluates. Inside an episode every
numpy call and Python method starts cold; one C call in their place took about
4 µs off a decision (bench/monitor_cost.py --episodes, interleaved runs).
CasADi stays the definition and the code generator; the machine code run is the
same generated function either way.

Without the interpreter's C headers no extension is built (`python_include`
is None) and callers keep CasADi's buffer call.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sysconfig
from pathlib import Path
from types import ModuleType

__all__ = ["entry_name", "entry_source", "load_entry", "python_include"]


def python_include() -> Path | None:
    """The directory holding the running interpreter's ``Python.h``, or None."""
    include = sysconfig.get_paths().get("include")
    if include and (Path(include) / "Python.h").is_file():
        return Path(include)
    return None


def entry_name(name: str) -> str:
    """The Python module name of Function `name`'s extension."""
    return f"rtaa_entry_{name}"


# The generated file defines `NAME`, `NAME_work`, `NAME_sparsity_in/out`,
# `NAME_n_in/out`, `NAME_checkout/release` and `NAME_incref/decref`; this calls them.
_ENTRY = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>

typedef struct {
  PyObject_HEAD
  Py_ssize_t n_views;
  Py_buffer *views;
  const casadi_real **arg;
  casadi_real **res;
  casadi_int *iw;
  casadi_real *w;
  int mem, checked_out;
  Py_ssize_t n_returned;
  const casadi_real **returned;
  Py_ssize_t *returned_size;
  Py_ssize_t head, table;
  Py_ssize_t fill_size;
  casadi_real *fill;
} rtaa_Bound;

/* Generated sparsity patterns are compressed: {nrow, ncol, 1} when dense, else
   {nrow, ncol, colind[ncol + 1] (starting at 0), row[nnz]}. */
static casadi_int rtaa_nnz(const casadi_int *sp) {
  return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
}

static int rtaa_take(rtaa_Bound *self, PyObject *array, const casadi_int *sp,
                     const char *what, Py_ssize_t i) {
  Py_buffer *view = &self->views[self->n_views];
  int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE;
  if (PyObject_GetBuffer(array, view, flags) < 0) return -1;
  self->n_views++;
  if (view->itemsize != (Py_ssize_t) sizeof(casadi_real) || !view->format
      || view->format[0] != 'd' || view->format[1] != 0) {
    PyErr_Format(PyExc_TypeError, "%s %zd: expected a C-contiguous float64 buffer", what, i);
    return -1;
  }
  if (view->len / (Py_ssize_t) sizeof(casadi_real) < (Py_ssize_t) rtaa_nnz(sp)) {
    PyErr_Format(PyExc_ValueError, "%s %zd: %zd numbers, the Function needs %zd", what, i,
                 view->len / (Py_ssize_t) sizeof(casadi_real), (Py_ssize_t) rtaa_nnz(sp));
    return -1;
  }
  return 0;
}

static void rtaa_dealloc(rtaa_Bound *self) {
  Py_ssize_t i;
  for (i = 0; i < self->n_views; ++i) PyBuffer_Release(&self->views[i]);
  if (self->checked_out) RTAA_NAME_release(self->mem);
  PyMem_Free(self->views);
  PyMem_Free(self->arg);
  PyMem_Free(self->res);
  PyMem_Free(self->iw);
  PyMem_Free(self->w);
  PyMem_Free(self->returned);
  PyMem_Free(self->returned_size);
  PyMem_Free(self->fill);
  RTAA_NAME_decref();
  Py_TYPE(self)->tp_free((PyObject *) self);
}

static PyObject *rtaa_new(PyTypeObject *type, PyObject *args, PyObject *kwargs) {
  PyObject *inputs, *outputs, *returned, *fill = NULL;
  Py_ssize_t head = -1, table = -1;
  static char *keywords[] = {"inputs", "outputs", "returned", "head", "table", "fill", NULL};
  casadi_int sz_arg, sz_res, sz_iw, sz_w, n_in = RTAA_NAME_n_in(), n_out = RTAA_NAME_n_out();
  Py_ssize_t i;
  rtaa_Bound *self;
  if (!PyArg_ParseTupleAndKeywords(args, kwargs, "O!O!O!|nnO!", keywords, &PyTuple_Type, &inputs,
                                   &PyTuple_Type, &outputs, &PyTuple_Type, &returned, &head,
                                   &table, &PyTuple_Type, &fill))
    return NULL;
  if (head < -1 || head >= n_in || table < -1 || table >= n_in || (table >= 0 && !fill)) {
    PyErr_SetString(PyExc_ValueError, "head and table must be inputs, and a table needs a fill");
    return NULL;
  }
  if (PyTuple_GET_SIZE(inputs) != n_in || PyTuple_GET_SIZE(outputs) != n_out) {
    PyErr_Format(PyExc_ValueError, "the Function has %zd inputs and %zd outputs, given %zd and %zd",
                 (Py_ssize_t) n_in, (Py_ssize_t) n_out, PyTuple_GET_SIZE(inputs),
                 PyTuple_GET_SIZE(outputs));
    return NULL;
  }
  self = (rtaa_Bound *) type->tp_alloc(type, 0);
  if (!self) return NULL;
  RTAA_NAME_incref();
  RTAA_NAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  self->views = PyMem_Calloc((size_t) (n_in + n_out), sizeof(Py_buffer));
  self->arg = PyMem_Calloc((size_t) (sz_arg > n_in ? sz_arg : n_in), sizeof(casadi_real *));
  self->res = PyMem_Calloc((size_t) (sz_res > n_out ? sz_res : n_out), sizeof(casadi_real *));
  self->iw = PyMem_Calloc((size_t) (sz_iw > 0 ? sz_iw : 1), sizeof(casadi_int));
  self->w = PyMem_Calloc((size_t) (sz_w > 0 ? sz_w : 1), sizeof(casadi_real));
  self->n_returned = PyTuple_GET_SIZE(returned);
  self->returned = PyMem_Calloc((size_t) self->n_returned + 1, sizeof(casadi_real *));
  self->returned_size = PyMem_Calloc((size_t) self->n_returned + 1, sizeof(Py_ssize_t));
  if (!self->views || !self->arg || !self->res || !self->iw || !self->w || !self->returned
      || !self->returned_size) {
    Py_DECREF(self);
    return PyErr_NoMemory();
  }
  for (i = 0; i < n_in; ++i) {
    if (rtaa_take(self, PyTuple_GET_ITEM(inputs, i), RTAA_NAME_sparsity_in(i), "input", i)) {
      Py_DECREF(self);
      return NULL;
    }
    self->arg[i] = (const casadi_real *) self->views[i].buf;
  }
  for (i = 0; i < n_out; ++i) {
    if (rtaa_take(self, PyTuple_GET_ITEM(outputs, i), RTAA_NAME_sparsity_out(i), "output", i)) {
      Py_DECREF(self);
      return NULL;
    }
    self->res[i] = (casadi_real *) self->views[n_in + i].buf;
  }
  for (i = 0; i < self->n_returned; ++i) {
    Py_ssize_t k = PyLong_AsSsize_t(PyTuple_GET_ITEM(returned, i));
    if (k == -1 && PyErr_Occurred()) {
      Py_DECREF(self);
      return NULL;
    }
    if (k < 0 || k >= n_out) {
      PyErr_Format(PyExc_ValueError, "returned output %zd: the Function has %zd outputs", k,
                   (Py_ssize_t) n_out);
      Py_DECREF(self);
      return NULL;
    }
    self->returned[i] = self->res[k];
    self->returned_size[i] = (Py_ssize_t) rtaa_nnz(RTAA_NAME_sparsity_out(k));
  }
  self->head = head;
  self->table = table;
  if (fill) {
    self->fill_size = PyTuple_GET_SIZE(fill);
    self->fill = PyMem_Calloc((size_t) self->fill_size + 1, sizeof(casadi_real));
    if (!self->fill) {
      Py_DECREF(self);
      return PyErr_NoMemory();
    }
    for (i = 0; i < self->fill_size; ++i) {
      self->fill[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(fill, i));
      if (self->fill[i] == -1.0 && PyErr_Occurred()) {
        Py_DECREF(self);
        return NULL;
      }
    }
    if (self->fill_size == 0
        || self->views[table].len % ((Py_ssize_t) sizeof(casadi_real) * self->fill_size)) {
      PyErr_SetString(PyExc_ValueError, "the table's buffer is not rows of the fill's size");
      Py_DECREF(self);
      return NULL;
    }
  }
  self->mem = RTAA_NAME_checkout();
  self->checked_out = 1;
  return (PyObject *) self;
}

static PyObject *rtaa_evaluate(rtaa_Bound *self, PyObject *unused) {
  Py_ssize_t i, j, n = 0, at = 0;
  PyObject *values;
  (void) unused;
  if (RTAA_NAME(self->arg, self->res, self->iw, self->w, self->mem)) {
    PyErr_SetString(PyExc_RuntimeError, "the compiled Function failed");
    return NULL;
  }
  for (i = 0; i < self->n_returned; ++i) n += self->returned_size[i];
  values = PyTuple_New(n);
  if (!values) return NULL;
  for (i = 0; i < self->n_returned; ++i) {
    for (j = 0; j < self->returned_size[i]; ++j) {
      PyObject *value = PyFloat_FromDouble(self->returned[i][j]);
      if (!value) {
        Py_DECREF(values);
        return NULL;
      }
      PyTuple_SET_ITEM(values, at++, value);
    }
  }
  return values;
}

/* The floats of the tuple `values` into input i, from its start; -1 with an error set. */
static int rtaa_write(rtaa_Bound *self, Py_ssize_t i, PyObject *values) {
  Py_ssize_t j, n;
  casadi_real *buffer;
  if (i < 0 || i >= (Py_ssize_t) RTAA_NAME_n_in()) {
    PyErr_Format(PyExc_ValueError, "input %zd: the Function has %zd inputs", i,
                 (Py_ssize_t) RTAA_NAME_n_in());
    return -1;
  }
  n = PyTuple_GET_SIZE(values);
  if (n > self->views[i].len / (Py_ssize_t) sizeof(casadi_real)) {
    PyErr_Format(PyExc_ValueError, "input %zd holds %zd numbers, given %zd", i,
                 self->views[i].len / (Py_ssize_t) sizeof(casadi_real), n);
    return -1;
  }
  buffer = (casadi_real *) self->views[i].buf;
  for (j = 0; j < n; ++j) {
    double value = PyFloat_AsDouble(PyTuple_GET_ITEM(values, j));
    if (value == -1.0 && PyErr_Occurred()) return -1;
    buffer[j] = value;
  }
  return 0;
}

/* put(i, values): the floats of the tuple `values` into input i, from its start. */
static PyObject *rtaa_put(rtaa_Bound *self, PyObject *const *args, Py_ssize_t nargs) {
  Py_ssize_t i;
  if (nargs != 2 || !PyTuple_Check(args[1])) {
    PyErr_SetString(PyExc_TypeError, "put(input, values): an input index and a tuple");
    return NULL;
  }
  i = PyLong_AsSsize_t(args[0]);
  if (i == -1 && PyErr_Occurred()) return NULL;
  if (rtaa_write(self, i, args[1])) return NULL;
  Py_RETURN_NONE;
}

/* The (rows, n) float64 table into the table input, a (rows, slots) C-order buffer:
   its first n columns, the fill in the others. */
static int rtaa_write_table(rtaa_Bound *self, PyObject *array) {
  Py_buffer view;
  Py_ssize_t rows = self->fill_size, slots, n, r, c;
  casadi_real *buffer = (casadi_real *) self->views[self->table].buf;
  const casadi_real *source;
  if (PyObject_GetBuffer(array, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_ND) < 0)
    return -1;
  slots = self->views[self->table].len / (Py_ssize_t) sizeof(casadi_real) / rows;
  if (view.itemsize != (Py_ssize_t) sizeof(casadi_real) || !view.format || view.format[0] != 'd'
      || view.format[1] != 0 || view.ndim != 2 || view.shape[0] != rows) {
    PyErr_Format(PyExc_TypeError, "the table must be a C-contiguous float64 (%zd, n) array", rows);
    PyBuffer_Release(&view);
    return -1;
  }
  n = view.shape[1];
  if (n > slots) {
    PyErr_Format(PyExc_ValueError, "%zd columns, but the table holds %zd", n, slots);
    PyBuffer_Release(&view);
    return -1;
  }
  source = (const casadi_real *) view.buf;
  for (r = 0; r < rows; ++r) {
    memcpy(buffer + r * slots, source + r * n, (size_t) n * sizeof(casadi_real));
    for (c = n; c < slots; ++c) buffer[r * slots + c] = self->fill[r];
  }
  PyBuffer_Release(&view);
  return 0;
}

/* call(values, table): values into the head input, the table into the table input, then
   evaluate: one call where a decision would make three. */
static PyObject *rtaa_call(rtaa_Bound *self, PyObject *const *args, Py_ssize_t nargs) {
  if (nargs != 2 || !PyTuple_Check(args[0])) {
    PyErr_SetString(PyExc_TypeError, "call(values, table): a tuple and an array");
    return NULL;
  }
  if (self->head < 0 || self->table < 0) {
    PyErr_SetString(PyExc_TypeError, "call needs a Bound made with a head and a table");
    return NULL;
  }
  if (rtaa_write(self, self->head, args[0]) || rtaa_write_table(self, args[1])) return NULL;
  return rtaa_evaluate(self, NULL);
}

static PyMethodDef rtaa_methods[] = {
  {"evaluate", (PyCFunction) rtaa_evaluate, METH_NOARGS,
   "Run the Function on the bound buffers; the returned outputs' values as floats."},
  {"put", (PyCFunction) (void (*)(void)) rtaa_put, METH_FASTCALL,
   "put(input, values): write the floats of a tuple into an input buffer, from its start."},
  {"call", (PyCFunction) (void (*)(void)) rtaa_call, METH_FASTCALL,
   "call(values, table): put the head values, write the table (unused columns filled), evaluate."},
  {NULL, NULL, 0, NULL}
};

static PyTypeObject rtaa_BoundType = {
  PyVarObject_HEAD_INIT(NULL, 0)
  .tp_name = "RTAA_MODULE.Bound",
  .tp_basicsize = sizeof(rtaa_Bound),
  .tp_dealloc = (destructor) rtaa_dealloc,
  .tp_flags = Py_TPFLAGS_DEFAULT,
  .tp_doc = "Bound(inputs, outputs, returned, head=-1, table=-1, fill=()): the Function on "
            "these buffers; `call` writes the head and table inputs and evaluates.",
  .tp_methods = rtaa_methods,
  .tp_new = rtaa_new,
};

static int rtaa_exec(PyObject *module) {
  if (PyType_Ready(&rtaa_BoundType) < 0) return -1;
  Py_INCREF(&rtaa_BoundType);
  if (PyModule_AddObject(module, "Bound", (PyObject *) &rtaa_BoundType) < 0) {
    Py_DECREF(&rtaa_BoundType);
    return -1;
  }
  return 0;
}

static PyModuleDef_Slot rtaa_slots[] = {{Py_mod_exec, rtaa_exec}, {0, NULL}};

static struct PyModuleDef rtaa_module = {
  PyModuleDef_HEAD_INIT, "RTAA_MODULE", "The thin call path of RTAA_NAME.", 0, NULL,
  rtaa_slots, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit_RTAA_MODULE(void) {
  return PyModuleDef_Init(&rtaa_module);
}
"""


def entry_source(name: str) -> str:
    """The extension's C for the generated Function `name`, to append to its file."""
    return _ENTRY.replace("RTAA_MODULE", entry_name(name)).replace("RTAA_NAME", name)


def load_entry(name: str, library: Path) -> ModuleType:
    """The extension module of Function `name` from the built `library`."""
    module_name = entry_name(name)
    loader = importlib.machinery.ExtensionFileLoader(module_name, str(library))
    spec = importlib.util.spec_from_file_location(module_name, library, loader=loader)
    if spec is None:
        raise ImportError(f"cannot load {library} as {module_name}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module
