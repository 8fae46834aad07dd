// Turns MuJoCo's fatal errors (mju_error) into error returns.
//
// MuJoCo calls `mju_user_error` on a fatal error and does not expect it to return.
// Our handler copies the message into a thread-local buffer and longjmps back to the
// `cur_*` wrapper that made the call. Only C frames (the wrapper, MuJoCo, the handler)
// lie between setjmp and longjmp, so no Rust frame is skipped. After such an error the
// mjData may be inconsistent: the Rust side marks it poisoned and resets it.
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <mujoco/mujoco.h>

static _Thread_local jmp_buf *cur_jmp = 0;
static _Thread_local char cur_msg[1024];

static void cur_error_handler(const char *msg) {
  strncpy(cur_msg, msg ? msg : "(no message)", sizeof(cur_msg) - 1);
  cur_msg[sizeof(cur_msg) - 1] = 0;
  if (cur_jmp) {
    longjmp(*cur_jmp, 1);
  }
  // An error outside any guarded call: nothing safe to return to. Never wait for Enter.
  fprintf(stderr, "curriculum: fatal MuJoCo error outside a guarded call: %s\n", cur_msg);
  abort();
}

static _Thread_local int cur_warnings = 0;
static _Thread_local char cur_warn_msg[1024];

static void cur_warning_handler(const char *msg) {
  // Count and keep the last message; the Rust side reads d->warning[] after each step.
  cur_warnings++;
  strncpy(cur_warn_msg, msg ? msg : "", sizeof(cur_warn_msg) - 1);
  cur_warn_msg[sizeof(cur_warn_msg) - 1] = 0;
}

void cur_install_handlers(void) {
  mju_user_error = cur_error_handler;
  mju_user_warning = cur_warning_handler;
}

const char *cur_last_error(void) { return cur_msg; }
const char *cur_last_warning(void) { return cur_warn_msg; }
int cur_warning_count(void) { return cur_warnings; }

#define GUARD(call)                 \
  jmp_buf env;                      \
  jmp_buf *prev = cur_jmp;          \
  if (setjmp(env) != 0) {           \
    cur_jmp = prev;                 \
    return 1;                       \
  }                                 \
  cur_jmp = &env;                   \
  call;                             \
  cur_jmp = prev;                   \
  return 0;

int cur_step(const mjModel *m, mjData *d) { GUARD(mj_step(m, d)) }

int cur_step_n(const mjModel *m, mjData *d, int n) {
  GUARD(for (int i = 0; i < n; i++) mj_step(m, d))
}

int cur_forward(const mjModel *m, mjData *d) { GUARD(mj_forward(m, d)) }

int cur_reset(const mjModel *m, mjData *d) { GUARD(mj_resetData(m, d)) }

int cur_make_data(const mjModel *m, mjData **out) { GUARD(*out = mj_makeData(m)) }

int cur_load_xml(const char *filename, const mjVFS *vfs, char *error, int error_sz, mjModel **out) {
  GUARD(*out = mj_loadXML(filename, vfs, error, error_sz))
}

int cur_copy_model(const mjModel *m, mjModel **out) { GUARD(*out = mj_copyModel(0, m)) }

// Rendering (src/mujoco/render.rs): the mjv/mjr calls that may raise mju_error (a GL
// context that cannot be set up, a scene too small) go through the same guard.
int cur_make_scene(const mjModel *m, mjvScene *scn, int maxgeom) {
  GUARD(mjv_makeScene(m, scn, maxgeom))
}

int cur_make_context(const mjModel *m, mjrContext *con, int fontscale) {
  GUARD(mjr_makeContext(m, con, fontscale); mjr_setBuffer(mjFB_OFFSCREEN, con))
}

int cur_update_scene(const mjModel *m, mjData *d, const mjvOption *opt, mjvCamera *cam,
                     mjvScene *scn) {
  GUARD(mjv_updateScene(m, d, opt, NULL, cam, mjCAT_ALL, scn))
}

int cur_render_read(mjrRect viewport, mjvScene *scn, const mjrContext *con, unsigned char *rgb) {
  GUARD(mjr_render(viewport, scn, con); mjr_readPixels(rgb, NULL, viewport, con))
}
