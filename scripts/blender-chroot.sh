#!/usr/bin/env bash
# A real Blender (Debian trixie's `blender` package, 4.3.2) in a debootstrap chroot,
# created once and reused.  Needs root (chroot, mount, unshare).
#
#   scripts/blender-chroot.sh setup      create/complete the chroot (idempotent)
#   scripts/blender-chroot.sh check      exit 0 if usable, else one line why and exit 3
#   scripts/blender-chroot.sh run [--bind HOSTDIR]... -- CMD ARGS...
#   scripts/blender-chroot.sh blender ARGS...          (= run -- blender ARGS...)
#
# Location: ${MOTION_TOOLKIT_CHROOT:-~/.cache/motion-toolkit/chroot-trixie}, where ~ is
# the account's home from passwd (/root), so a caller's HOME=/tmp/x does not move it
# (outside the checkout, so fresh clones reuse it); `.ready` inside it is written
# only after a complete install, so an interrupted setup is redone.
#
# `run` works in a private mount namespace (unshare --mount --propagation private):
# /proc, /dev, /sys, the host's /tmp, this checkout and every --bind dir are
# mounted at the same absolute paths inside the chroot; the mounts vanish with the
# process, so concurrent runs do not interfere and nothing is left mounted.  The
# caller's environment passes through (HOME, BLENDER_USER_RESOURCES, ... as set),
# except PATH (reset to the chroot's standard one) and PYTHONHOME/LD_PRELOAD/
# LD_LIBRARY_PATH (dropped: host values would break the chroot's Python/libs).
#
# GUI (Xvfb + Mesa llvmpipe software GL, no env vars needed) -- verified to work:
#   scripts/blender-chroot.sh run -- xvfb-run -a -s "-screen 0 1280x800x24" \
#       blender --factory-startup --python-expr "$EXPR"
# with EXPR (screenshot via ImageMagick's `import`, then quit):
#   import bpy, subprocess
#   bpy.context.preferences.view.show_splash = False
#   def shot():
#       subprocess.run(["import", "-window", "root", "/tmp/shot.png"], check=True)
#       bpy.ops.wm.quit_blender()
#   bpy.app.timers.register(shot, first_interval=3.0)
# NOT bpy.ops.screen.screenshot: under Xvfb+llvmpipe it reads the GL front buffer
# and saves an all-black PNG (it still "succeeds").  LIBGL_ALWAYS_SOFTWARE=1 is
# harmless but unnecessary; GALLIUM_DRIVER=softpipe makes Blender fail (GL < 4.3).
# See scripts/README-chroot.md for sizes, timings and pitfalls.
set -euo pipefail

SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
REPO_ROOT="$(cd "$SCRIPT_DIR/.." && pwd -P)"
# The default uses the account's home from passwd, not $HOME: callers (tests) run
# with HOME=/tmp/somewhere and must still find the shared chroot.
USER_HOME="$(getent passwd "$(id -u)" 2>/dev/null | cut -d: -f6)" || true
CHROOT="${MOTION_TOOLKIT_CHROOT:-${USER_HOME:-$HOME}/.cache/motion-toolkit/chroot-trixie}"
SUITE=trixie
MIRROR="${MOTION_TOOLKIT_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
# Keep in sync with README-chroot.md.  The list is stored in .ready; changing it
# makes `setup` install the difference and `check` report "not ready" until then.
PACKAGES=(blender python3-numpy python3-pytest xvfb xauth libgl1-mesa-dri xdotool x11-utils imagemagick)
STD_PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin

die() { echo "blender-chroot: $*" >&2; exit 1; }
log() { echo "blender-chroot: $*" >&2; }

usage() {
    sed -n '4,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,3\}//' >&2
    exit 2
}

# Any mount points currently below $CHROOT in this (host) namespace?
mounts_below_chroot() {
    local real
    real="$(realpath -m "$CHROOT")"
    awk -v d="$real/" 'index($2 "/", d) == 1 { print $2 }' /proc/self/mounts
}

marker_wanted() { printf '%s\n' "suite=$SUITE" "packages=${PACKAGES[*]}"; }

is_ready() {
    [ -f "$CHROOT/.ready" ] && [ "$(cat "$CHROOT/.ready")" = "$(marker_wanted)" ]
}

# Why the chroot cannot be used right now ("" if it can).
why_not_usable() {
    if [ "$(id -u)" != 0 ]; then echo "cannot chroot: not root"; return; fi
    if ! command -v unshare >/dev/null 2>&1; then echo "cannot chroot: no unshare (util-linux)"; return; fi
    if ! unshare --mount --propagation private true 2>/dev/null; then
        echo "cannot chroot: unshare --mount not permitted here"; return
    fi
    if [ ! -f "$CHROOT/.ready" ]; then
        echo "chroot not set up at $CHROOT (run: scripts/blender-chroot.sh setup)"; return
    fi
    if ! is_ready; then
        echo "chroot at $CHROOT is outdated (package list changed; run: scripts/blender-chroot.sh setup)"; return
    fi
    if [ ! -x "$CHROOT/usr/bin/blender" ]; then echo "chroot at $CHROOT has no /usr/bin/blender"; return; fi
    if ! chroot "$CHROOT" /bin/true 2>/dev/null; then echo "cannot chroot into $CHROOT"; return; fi
}

cmd_check() {
    [ $# -eq 0 ] || usage
    local why
    why="$(why_not_usable)"
    if [ -n "$why" ]; then echo "$why"; exit 3; fi
    exit 0
}

# Internal: runs inside `unshare --mount --propagation private`.  Mounts, then
# execs chroot.  Args: [BINDDIR]... -- CMD ARGS...
inner() {
    local binds=()
    while [ $# -gt 0 ] && [ "$1" != -- ]; do binds+=("$1"); shift; done
    [ "${1:-}" = -- ] || die "internal error: inner without --"
    shift
    mount -t proc proc "$CHROOT/proc"
    mount --rbind /sys "$CHROOT/sys"
    mount --rbind /dev "$CHROOT/dev"
    mount --bind /tmp "$CHROOT/tmp"
    local d
    for d in "$REPO_ROOT" "${binds[@]}"; do
        # Paths under /tmp are already visible through the /tmp bind.
        case "$d/" in /tmp/*) continue ;; esac
        mkdir -p "$CHROOT$d"
        mount --rbind "$d" "$CHROOT$d"
    done
    # A host resolv.conf makes apt inside work (setup); harmless otherwise.
    if [ -f /etc/resolv.conf ] && [ -f "$CHROOT/etc/resolv.conf" ]; then
        mount --bind /etc/resolv.conf "$CHROOT/etc/resolv.conf" 2>/dev/null || true
    fi
    local cwd=/
    [ -d "$CHROOT$PWD" ] && cwd="$PWD"
    # shellcheck disable=SC2016  # $1/$@ are expanded by the inner sh
    exec env -u PYTHONHOME -u LD_PRELOAD -u LD_LIBRARY_PATH PATH="$STD_PATH" \
        chroot "$CHROOT" /bin/sh -c 'cd "$1" 2>/dev/null || cd /; shift; exec "$@"' sh "$cwd" "$@"
}

# Enter the chroot (needs it bootstrapped, not necessarily .ready).
enter() {
    local binds=() d
    while [ $# -gt 0 ] && [ "$1" != -- ]; do binds+=("$1"); shift; done
    shift
    [ $# -gt 0 ] || die "no command given"
    exec unshare --mount --propagation private -- \
        "$SCRIPT_DIR/blender-chroot.sh" __inner "${binds[@]}" -- "$@"
}

cmd_run() {
    local binds=() d
    while [ $# -gt 0 ]; do
        case "$1" in
            --bind)
                [ $# -ge 2 ] || die "--bind needs a directory"
                [ -d "$2" ] || die "--bind $2: not a directory"
                d="$(cd "$2" && pwd -P)"
                binds+=("$d"); shift 2 ;;
            --bind=*)
                d="${1#--bind=}"
                [ -d "$d" ] || die "--bind $d: not a directory"
                binds+=("$(cd "$d" && pwd -P)"); shift ;;
            --) shift; break ;;
            *) die "run: expected --bind DIR or --, got '$1' (usage: run [--bind DIR]... -- CMD ARGS...)" ;;
        esac
    done
    [ $# -gt 0 ] || die "run: no command given (usage: run [--bind DIR]... -- CMD ARGS...)"
    local why
    why="$(why_not_usable)"
    [ -z "$why" ] || die "$why"
    enter "${binds[@]}" -- "$@"
}

cmd_setup() {
    [ $# -eq 0 ] || usage
    [ "$(id -u)" = 0 ] || die "cannot chroot: not root"
    if is_ready; then log "ready: $CHROOT"; return 0; fi
    mkdir -p "$(dirname "$CHROOT")"
    # One setup at a time (parallel test workers may all call setup).
    exec 9>"$CHROOT.lock"
    flock 9
    if is_ready; then log "ready: $CHROOT"; return 0; fi
    local start=$SECONDS
    if ! command -v debootstrap >/dev/null 2>&1; then
        log "installing debootstrap on the host"
        { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap; } >&2 \
            || die "cannot chroot: no debootstrap (apt-get install debootstrap failed)"
    fi
    local leftover
    leftover="$(mounts_below_chroot)"
    [ -z "$leftover" ] || die "refusing to touch $CHROOT: something is mounted below it: $leftover"

    if [ ! -f "$CHROOT/.bootstrapped" ]; then
        if [ -e "$CHROOT" ]; then
            log "removing incomplete chroot $CHROOT"
            rm -rf --one-file-system "$CHROOT"
        fi
        log "debootstrap $SUITE into $CHROOT from $MIRROR (a few minutes)"
        debootstrap --variant=minbase "$SUITE" "$CHROOT" "$MIRROR" >&2 \
            || die "debootstrap failed (no network? see $CHROOT/debootstrap/debootstrap.log)"
        # Smaller chroot: no docs, man pages or translations of system packages.
        cat > "$CHROOT/etc/dpkg/dpkg.cfg.d/01-nodoc" <<'EOF'
path-exclude=/usr/share/doc/*
path-include=/usr/share/doc/*/copyright
path-exclude=/usr/share/man/*
path-exclude=/usr/share/info/*
path-exclude=/usr/share/locale/*
path-include=/usr/share/locale/locale.alias
EOF
        # Never start services inside the chroot.
        printf '#!/bin/sh\nexit 101\n' > "$CHROOT/usr/sbin/policy-rc.d"
        chmod 755 "$CHROOT/usr/sbin/policy-rc.d"
        touch "$CHROOT/.bootstrapped"
    fi

    log "installing ${PACKAGES[*]} (several minutes)"
    # Run in a subshell so `enter`'s exec does not replace this script.
    # shellcheck disable=SC2016  # "$@" is expanded by the inner sh
    ( enter -- /bin/sh -c '
        set -e
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq --no-install-recommends "$@" >/dev/null
        apt-get clean
        rm -rf /var/lib/apt/lists/*
        # Blender reads /etc/mtab (else: "could not get a list of mounted file-systems").
        [ -e /etc/mtab ] || ln -s ../proc/self/mounts /etc/mtab
      ' sh "${PACKAGES[@]}" ) >&2 || die "apt-get install inside the chroot failed (no network?)"

    local ver
    ver="$( ( enter -- blender --version ) 2>/dev/null | head -n1)" || true
    case "$ver" in
        "Blender "*) log "installed: $ver" ;;
        *) die "blender --version inside the chroot failed (got: '$ver')" ;;
    esac
    marker_wanted > "$CHROOT/.ready"
    log "ready: $CHROOT ($((SECONDS - start)) s, $(du -sh --one-file-system "$CHROOT" 2>/dev/null | cut -f1))"
}

main() {
    [ $# -gt 0 ] || usage
    local sub="$1"; shift
    case "$sub" in
        setup) cmd_setup "$@" ;;
        check) cmd_check "$@" ;;
        run) cmd_run "$@" ;;
        blender) cmd_run -- blender "$@" ;;
        __inner) inner "$@" ;;
        -h|--help|help) usage ;;
        *) echo "blender-chroot: unknown subcommand '$sub'" >&2; usage ;;
    esac
}

main "$@"
