#!/usr/bin/env bash
# One entry point for everything a fresh machine needs:
#   bash scripts/dev.sh test   -> install (Debian + Python), lint, run the test suite
#   bash scripts/dev.sh demo   -> install, then open napari on the embedded sample
# Extra arguments after the verb go to the underlying tool (pytest / the app).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
# Qt/OpenGL headless (HEADLESS.md); the kernels split their work over Python threads,
# so numba needs no OpenMP threading layer
DEBIAN_PKGS="xvfb xauth libgl1 libegl1 libgl1-mesa-dri libxkbcommon-x11-0 libxcb-cursor0
  libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-render-util0 libxcb-randr0
  libxcb-shape0 libxcb-xfixes0 libxcb-xkb1 libdbus-1-3 libfontconfig1"

install_debian() {
  local missing=()
  for p in $DEBIAN_PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    local sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    echo "installing Debian packages: ${missing[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  fi
}

install_python() {
  if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
  fi
  # Re-install only when the project's metadata changed since the last install.
  local stamp="$VENV/.installed-$(sha1sum pyproject.toml | cut -c1-12)"
  if [ ! -f "$stamp" ]; then
    # uv fetches and unpacks the ~370 MB of wheels in parallel: ~15 s here, where pip took
    # ~2 min (issue 23: the fresh-clone test command); pip does it when uv cannot be had.
    # Byte-compiled at install, as pip does: where PYTHONDONTWRITEBYTECODE is set (here)
    # every process would otherwise parse napari, scipy … from source (import 14 s → 6 s)
    if ! { "$VENV/bin/python" -m pip install -q uv &&
           "$VENV/bin/uv" pip install -q --native-tls --compile-bytecode \
             --python "$VENV/bin/python" -e ".[pyqt6,test]"; }; then
      echo "uv unavailable: installing with pip"
      "$VENV/bin/python" -m pip install -q --upgrade pip
      "$VENV/bin/python" -m pip install -q -e ".[pyqt6,test]"
    fi
    touch "$stamp"
  fi
}

# Qt's offscreen platform cannot render napari here: tests and the demo use Xvfb instead
unset QT_QPA_PLATFORM
verb=${1:-test}; shift || true
install_debian
install_python
# the package's own byte code too (an editable install has none), for the same reason; a
# no-op for files unchanged since the last run
"$VENV/bin/python" -m compileall -q src >/dev/null || true
# compile the numba kernels into numba's own cache now (no NUMBA_CACHE_DIR: the place napari,
# scripts and the CLI find too), so the first Build/Flatten/drag in napari loads them
# instead of compiling; one progress line per stage, a no-op when the cache is warm
echo "compiling the numba kernels (first run only)"
"$VENV/bin/python" -m napari_curved_sections.plugin.warmup
case "$verb" in
  test)
    "$VENV/bin/ruff" check src tests benchmarks
    "$VENV/bin/ruff" format --check src tests benchmarks
    # every core (pytest-xdist; an idle worker takes tests queued on a busy one) unless the
    # caller chose: `-n 0` runs in one process
    case " $* " in
      *" -n"*|*" --numprocesses"*|*" -p no:xdist "*|*" --pdb "*) ;;
      *) set -- -n auto --dist worksteal "$@" ;;
    esac
    "$VENV/bin/python" -m pytest "$@"
    ;;
  demo)
    if [ -z "${DISPLAY:-}" ]; then
      # no screen: an invisible window is of no use, so render the demo to a PNG and exit
      case " $* " in
        *" --screenshot "*) ;;
        *) mkdir -p out; set -- "$@" --screenshot out/demo.png
           echo "no DISPLAY: rendering the demo to out/demo.png (run with a display to use it)" ;;
      esac
      exec xvfb-run -a -s "-screen 0 1600x1000x24" "$VENV/bin/napari-curved-sections" "$@"
    fi
    exec "$VENV/bin/napari-curved-sections" "$@"
    ;;
  bench)
    "$VENV/bin/python" -m benchmarks "$@"
    ;;
  *) echo "usage: scripts/dev.sh test|demo|bench [args]" >&2; exit 2 ;;
esac
