/*
 * Compiled inner loops of the model's fast path (plazer.model), exact integer arithmetic.
 *
 * The NumPy fast path spends most of a frame on the horizontal pass of the lit rows and on finding each
 * line's strongest run among the lit pixels: many small array operations, each allocating and walking
 * temporaries.  Here both are one walk over the lit rows' bytes, laid out so that the compiler vectorises
 * across lines (every line's run state advances one step per row of the image), which is also how the
 * gateware keeps one run state per column.  plazer.model falls back to NumPy when this module is not built;
 * the tests compare both with the plain transcription of the spec.
 *
 * Integer widths: a frame is at most 4096 pixels a side and a weight at most 255, so a run's S0 is below
 * 255 * 4096 and its M = sum(w * index) below 255 * (0 + 1 + ... + 4095) < 2**32: uint32 holds both.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

#define MAX_TAPS 31

/* A 2-D buffer of `itemsize`-byte items whose rows may be strided but whose items are contiguous. */
static int get_image(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize, int writable, const char *name)
{
	int flags = PyBUF_STRIDES | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);

	if (PyObject_GetBuffer(obj, view, flags) < 0)
		return -1;
	if (view->ndim != 2 || view->itemsize != itemsize || view->strides[1] != itemsize ||
	    view->strides[0] < view->shape[1] * itemsize) {
		PyErr_Format(PyExc_ValueError, "%s must be a 2-D array of %zd-byte items with contiguous rows",
			     name, itemsize);
		PyBuffer_Release(view);
		return -1;
	}
	return 0;
}

/* A contiguous 1-D buffer of uint32 of length n. */
static int get_vector(PyObject *obj, Py_buffer *view, Py_ssize_t n, int writable, const char *name)
{
	int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);

	if (PyObject_GetBuffer(obj, view, flags) < 0)
		return -1;
	if (view->ndim != 1 || view->itemsize != 4 || view->shape[0] != n ||
	    (view->format && strchr("IL", view->format[strlen(view->format) - 1]) == NULL)) {
		PyErr_Format(PyExc_ValueError, "%s must be a 1-D uint32 array of length %zd", name, n);
		PyBuffer_Release(view);
		return -1;
	}
	return 0;
}

/*
 * Where the compiler and the platform can pick a function's variant at load time (GNU ifunc on x86-64 Linux),
 * the hot loops are also built for AVX2: twice the lanes, and a one-instruction byte widening.
 */
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__)
#define HOT __attribute__((target_clones("avx2", "default")))
#else
#define HOT
#endif

/* Outputs are computed in blocks of this many columns; a block no lit pixel can reach is skipped. */
#define BLOCK 32

/*
 * weights(band, kernel, shift, threshold, out): the horizontal pass of each row of `band` (the vertical
 * pass's bytes), min(255, (sum(k[j] * b[x - h + j]) + 2**(shift-1)) >> shift), less the threshold and
 * floored at 0 (the sub-pixel weight); 0 in the h columns at each edge, where the window is incomplete.
 *
 * When the taps sum to at most 2**shift, a pass is at most the largest byte of its window, so a block of
 * outputs whose windows hold no byte above the threshold weighs 0 and is not computed: the lit rows are lit
 * only where the line crosses them.
 */
HOT static void weight_rows(const uint8_t *band, Py_ssize_t rows, Py_ssize_t width, Py_ssize_t bstride,
			    const uint32_t *k, int taps, int shift, uint32_t threshold, uint8_t *out,
			    Py_ssize_t ostride)
{
	uint32_t acc[BLOCK];
	const uint32_t rnd = (1u << shift) >> 1;
	const int h = taps / 2;
	const Py_ssize_t inner = width - 2 * h;
	uint32_t ksum = 0;

	for (int j = 0; j < taps; j++)
		ksum += k[j];
	const int bounded = ksum <= (1u << shift);

	for (Py_ssize_t r = 0; r < rows; r++) {
		const uint8_t *b = band + r * bstride;
		uint8_t *o = out + r * ostride;

		memset(o, 0, (size_t)width);
		for (Py_ssize_t x0 = 0; x0 < inner; x0 += BLOCK) {
			const Py_ssize_t n = inner - x0 < BLOCK ? inner - x0 : BLOCK;
			const uint8_t *bx = b + x0;

			if (bounded) {
				uint8_t peak = 0;

				for (Py_ssize_t x = 0; x < n + 2 * h; x++)
					peak = bx[x] > peak ? bx[x] : peak;
				if (peak <= threshold)
					continue;
			}
			for (Py_ssize_t x = 0; x < n; x++)
				acc[x] = rnd + k[0] * bx[x];
			for (int j = 1; j < taps; j++) {
				const uint32_t kj = k[j];
				const uint8_t *bj = bx + j;

				for (Py_ssize_t x = 0; x < n; x++)
					acc[x] += kj * bj[x];
			}
			for (Py_ssize_t x = 0; x < n; x++) {
				uint32_t v = acc[x] >> shift;

				v = v > 255 ? 255 : v;
				o[x0 + h + x] = (uint8_t)(v > threshold ? v - threshold : 0);
			}
		}
	}
}

static PyObject *kernels_weights(PyObject *self, PyObject *args)
{
	PyObject *band_obj, *kernel_obj, *out_obj;
	int shift;
	unsigned int threshold;
	Py_buffer band, out;
	uint32_t k[MAX_TAPS];
	Py_ssize_t taps;

	(void)self;
	if (!PyArg_ParseTuple(args, "OOiIO", &band_obj, &kernel_obj, &shift, &threshold, &out_obj))
		return NULL;
	kernel_obj = PySequence_Fast(kernel_obj, "kernel must be a sequence of ints");
	if (kernel_obj == NULL)
		return NULL;
	taps = PySequence_Fast_GET_SIZE(kernel_obj);
	if (taps < 1 || taps > MAX_TAPS || taps % 2 == 0 || shift < 1 || shift > 16 || threshold > 255) {
		Py_DECREF(kernel_obj);
		PyErr_SetString(PyExc_ValueError, "kernel must have an odd number of taps up to 31, shift 1..16, "
				"threshold 0..255");
		return NULL;
	}
	for (Py_ssize_t j = 0; j < taps; j++) {
		long v = PyLong_AsLong(PySequence_Fast_GET_ITEM(kernel_obj, j));

		if (v == -1 && PyErr_Occurred()) {
			Py_DECREF(kernel_obj);
			return NULL;
		}
		if (v < 0 || v > 0xffff) {
			Py_DECREF(kernel_obj);
			PyErr_SetString(PyExc_ValueError, "kernel taps must be 0..65535");
			return NULL;
		}
		k[j] = (uint32_t)v;
	}
	Py_DECREF(kernel_obj);
	if (get_image(band_obj, &band, 1, 0, "band") < 0)
		return NULL;
	if (get_image(out_obj, &out, 1, 1, "out") < 0) {
		PyBuffer_Release(&band);
		return NULL;
	}
	if (out.shape[0] != band.shape[0] || out.shape[1] != band.shape[1]) {
		PyErr_SetString(PyExc_ValueError, "out must have band's shape");
	} else {
		Py_BEGIN_ALLOW_THREADS
		weight_rows(band.buf, band.shape[0], band.shape[1], band.strides[0], k, (int)taps, shift,
			    threshold, out.buf, out.strides[0]);
		Py_END_ALLOW_THREADS
	}
	PyBuffer_Release(&band);
	PyBuffer_Release(&out);
	if (PyErr_Occurred())
		return NULL;
	Py_RETURN_NONE;
}

/*
 * The strongest run of each column of `w` (a line per column, one step per row): S0 and M = sum(w * index[row])
 * of the run of non-zero weights with the largest S0, the first one on a tie (the gateware replaces its best
 * run only on a strictly larger sum); 0 and 0 for a column with no lit pixel.  `s0` and `m` double as the
 * best-run state, `cs` and `cm` hold the run in progress.
 */
HOT static void column_runs(const uint8_t *w, Py_ssize_t steps, Py_ssize_t lines, Py_ssize_t stride,
			const uint32_t *index, uint32_t *s0, uint32_t *m, uint32_t *cs, uint32_t *cm)
{
	memset(s0, 0, sizeof(*s0) * (size_t)lines);
	memset(m, 0, sizeof(*m) * (size_t)lines);
	memset(cs, 0, sizeof(*cs) * (size_t)lines);
	memset(cm, 0, sizeof(*cm) * (size_t)lines);
	for (Py_ssize_t i = 0; i < steps; i++) {
		const uint8_t *row = w + i * stride;
		const uint32_t at = index[i];

		for (Py_ssize_t j = 0; j < lines; j++) {
			const uint32_t v = row[j];
			const uint32_t s = cs[j], mm = cm[j];
			const int ends = (v == 0) & (s > s0[j]);

			s0[j] = ends ? s : s0[j];
			m[j] = ends ? mm : m[j];
			cs[j] = v ? s + v : 0;
			cm[j] = v ? mm + v * at : 0;
		}
	}
	for (Py_ssize_t j = 0; j < lines; j++) {
		const int ends = cs[j] > s0[j];

		s0[j] = ends ? cs[j] : s0[j];
		m[j] = ends ? cm[j] : m[j];
	}
}

static PyObject *kernels_column_runs(PyObject *self, PyObject *args)
{
	PyObject *w_obj, *index_obj, *s0_obj, *m_obj;
	Py_buffer w, index, s0, m;
	uint32_t *scratch;

	(void)self;
	if (!PyArg_ParseTuple(args, "OOOO", &w_obj, &index_obj, &s0_obj, &m_obj))
		return NULL;
	if (get_image(w_obj, &w, 1, 0, "w") < 0)
		return NULL;
	if (get_vector(index_obj, &index, w.shape[0], 0, "index") < 0)
		goto release_w;
	if (get_vector(s0_obj, &s0, w.shape[1], 1, "s0") < 0)
		goto release_index;
	if (get_vector(m_obj, &m, w.shape[1], 1, "m") < 0)
		goto release_s0;
	scratch = PyMem_Malloc(sizeof(uint32_t) * 2 * (size_t)(w.shape[1] ? w.shape[1] : 1));
	if (scratch == NULL) {
		PyErr_NoMemory();
	} else {
		Py_BEGIN_ALLOW_THREADS
		column_runs(w.buf, w.shape[0], w.shape[1], w.strides[0], index.buf, s0.buf, m.buf, scratch,
			    scratch + w.shape[1]);
		Py_END_ALLOW_THREADS
		PyMem_Free(scratch);
	}
	PyBuffer_Release(&m);
release_s0:
	PyBuffer_Release(&s0);
release_index:
	PyBuffer_Release(&index);
release_w:
	PyBuffer_Release(&w);
	if (PyErr_Occurred())
		return NULL;
	Py_RETURN_NONE;
}

static PyMethodDef kernels_methods[] = {
	{ "weights", kernels_weights, METH_VARARGS,
	  "weights(band, kernel, shift, threshold, out): horizontal pass and sub-pixel weight of each row." },
	{ "column_runs", kernels_column_runs, METH_VARARGS,
	  "column_runs(w, index, s0, m): S0 and M of each column's strongest run of non-zero weights." },
	{ NULL, NULL, 0, NULL }
};

static struct PyModuleDef kernels_module = {
	PyModuleDef_HEAD_INIT, "plazer._kernels",
	"Compiled inner loops of plazer.model's fast path (exact integer arithmetic).", -1, kernels_methods,
	NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit__kernels(void)
{
	return PyModule_Create(&kernels_module);
}
