// An offscreen OpenGL context for MuJoCo's renderer, through OSMesa (software, no
// display). build.rs compiles this file with CUR_HAVE_OSMESA and links -lOSMesa when
// /usr/include/GL/osmesa.h exists; otherwise the stub below is compiled and creating a
// context fails with a message saying what to install. EGL is never loaded: MuJoCo
// would pick it and fail with a gladLoadGL error.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void cur_gl_msg(char *err, int err_sz, const char *msg) {
  if (err && err_sz > 0) {
    strncpy(err, msg, (size_t)err_sz - 1);
    err[err_sz - 1] = 0;
  }
}

#ifdef CUR_HAVE_OSMESA
#include <GL/osmesa.h>

typedef struct cur_gl {
  OSMesaContext ctx;
  unsigned char *buf;
  int width, height;
} cur_gl;

int cur_gl_available(void) { return 1; }

// Create a 24-bit depth, 8-bit stencil RGBA context with a width x height buffer and make
// it current on the calling thread. Returns 0 and *out on success, 1 and a message.
int cur_gl_create(int width, int height, void **out, char *err, int err_sz) {
  *out = 0;
  if (width <= 0 || height <= 0) {
    cur_gl_msg(err, err_sz, "image size must be positive");
    return 1;
  }
  cur_gl *g = (cur_gl *)calloc(1, sizeof(cur_gl));
  if (!g) {
    cur_gl_msg(err, err_sz, "out of memory");
    return 1;
  }
  g->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, NULL);
  if (!g->ctx) {
    free(g);
    cur_gl_msg(err, err_sz, "OSMesaCreateContextExt failed");
    return 1;
  }
  g->buf = (unsigned char *)malloc((size_t)width * (size_t)height * 4);
  if (!g->buf) {
    OSMesaDestroyContext(g->ctx);
    free(g);
    cur_gl_msg(err, err_sz, "out of memory for the OSMesa buffer");
    return 1;
  }
  g->width = width;
  g->height = height;
  if (!OSMesaMakeCurrent(g->ctx, g->buf, GL_UNSIGNED_BYTE, width, height)) {
    OSMesaDestroyContext(g->ctx);
    free(g->buf);
    free(g);
    cur_gl_msg(err, err_sz, "OSMesaMakeCurrent failed");
    return 1;
  }
  *out = g;
  return 0;
}

// Make the context current on the calling thread again (0 = ok).
int cur_gl_make_current(void *p) {
  cur_gl *g = (cur_gl *)p;
  return OSMesaMakeCurrent(g->ctx, g->buf, GL_UNSIGNED_BYTE, g->width, g->height) ? 0 : 1;
}

void cur_gl_destroy(void *p) {
  cur_gl *g = (cur_gl *)p;
  if (!g) return;
  OSMesaDestroyContext(g->ctx);
  free(g->buf);
  free(g);
}

#else

int cur_gl_available(void) { return 0; }

int cur_gl_create(int width, int height, void **out, char *err, int err_sz) {
  (void)width;
  (void)height;
  *out = 0;
  cur_gl_msg(err, err_sz,
             "this build has no offscreen OpenGL: OSMesa was not found when it was compiled. "
             "Install it with `apt-get install -y libosmesa6-dev`, then rebuild");
  return 1;
}

int cur_gl_make_current(void *p) {
  (void)p;
  return 1;
}

void cur_gl_destroy(void *p) { (void)p; }

#endif
