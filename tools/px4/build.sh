#!/usr/bin/env bash
# Build PX4 SITL with SIH (software-in-the-hardware physics) as the project's test peer.
#
# Usage: tools/px4/build.sh PX4_TREE [BUILD_DIR]
#
#   PX4_TREE   a PX4-Autopilot work tree checked out at PX4_COMMIT (below), with the
#              submodules listed in SUBMODULES at PX4's pinned commits.
#   BUILD_DIR  default: PX4_TREE/../build. The binary is BUILD_DIR/bin/px4.
#
# Environment: PX4_VENV (default PX4_TREE/../venv): a venv for PX4's Python build deps
# (kept apart from the project venv); JOBS (default 2); NICE (default 5).
#
# What it does
#   1. checks the commit and the submodules (no network: GIT_SUBMODULES_ARE_EVIL=1);
#   2. writes the board variant boards/px4/sitl/sih.px4board (DROPPED below);
#   3. makes rcS's last line `replay trystart || true` (replay is dropped);
#   4. configures with cmake (CONFIG=px4_sitl_sih, Ninja) and builds with ninja -j$JOBS.
#
# PX4_COMMIT  02e73e3b (PX4 main 2026-03-02; mirror UM-iRaL/PX4-Autopilot-2026), with a
#             local tag v1.18.0-alpha0 so PX4's version scripts find a release tag.
# SUBMODULES  (path, upstream, commit as pinned by `git ls-tree 02e73e3b <path>`)
#   src/modules/mavlink/mavlink            mavlink/mavlink        51a47ee9aed1216532f2eefbfe8d260a2e3cabcc
#   .../mavlink/pymavlink                  ArduPilot/pymavlink    5977f44504f01715a44bed44a4601e6c12cef92d
#   src/drivers/gps/devices                PX4/PX4-GPSDrivers     5ed844c374646bfa2b41461c909a3b4df1a17233
#   src/lib/events/libevents               mavlink/libevents      9ef591c447fe0386d698bf6fb9a6d27e43988ee4
#   src/lib/heatshrink/heatshrink          PX4/heatshrink         052e6de72f67f1777198bce98f3de62f7f3c16a0
# DROPPED (why)
#   gyro_fft (CMSIS table file missing from the snapshot), uxrce_dds_client (its build downloads
#   from the network), Gazebo bridge/msgs/plugins (no Gazebo), fixed-wing/VTOL/rover/UUV/airship
#   modules (multicopter only), LPE and attitude_estimator_q (EKF2 only), replay, examples,
#   septentrio, msp_osd (unused drivers).
set -euo pipefail

PX4_COMMIT=02e73e3b
die() { echo "build.sh: $*" >&2; exit 1; }

[[ $# -ge 1 ]] || die "usage: build.sh PX4_TREE [BUILD_DIR]"
TREE=$(cd "$1" 2>/dev/null && pwd) || die "no such PX4 tree: $1"
BUILD=${2:-$TREE/../build}
VENV=${PX4_VENV:-$TREE/../venv}
JOBS=${JOBS:-2}
NICE=${NICE:-5}

[[ -f $TREE/boards/px4/sitl/default.px4board ]] || die "$TREE is not a PX4 tree"
head=$(git -C "$TREE" rev-parse --short=8 HEAD)
[[ $head == "$PX4_COMMIT" ]] || echo "build.sh: warning: $TREE is at $head, not $PX4_COMMIT" >&2
git -C "$TREE" rev-parse -q --verify refs/tags/v1.18.0-alpha0 >/dev/null \
  || git -C "$TREE" tag v1.18.0-alpha0
for sm in src/modules/mavlink/mavlink src/modules/mavlink/mavlink/pymavlink \
          src/drivers/gps/devices src/lib/events/libevents src/lib/heatshrink/heatshrink; do
  [[ -n $(ls -A "$TREE/$sm" 2>/dev/null) ]] || die "submodule $sm is empty (see SUBMODULES in this script)"
done

cat > "$TREE/boards/px4/sitl/sih.px4board" <<'BOARD'
# px4_sitl_sih: px4_sitl without the modules the project's test peer does not need (tools/px4/build.sh)
CONFIG_MODULES_GYRO_FFT=n
CONFIG_MODULES_UXRCE_DDS_CLIENT=n
CONFIG_MODULES_SIMULATION_GZ_MSGS=n
CONFIG_MODULES_SIMULATION_GZ_BRIDGE=n
CONFIG_MODULES_SIMULATION_GZ_PLUGINS=n
CONFIG_MODULES_AIRSHIP_ATT_CONTROL=n
CONFIG_MODULES_AIRSPEED_SELECTOR=n
CONFIG_MODULES_FW_ATT_CONTROL=n
CONFIG_MODULES_FW_AUTOTUNE_ATTITUDE_CONTROL=n
CONFIG_MODULES_FW_MODE_MANAGER=n
CONFIG_MODULES_FW_LATERAL_LONGITUDINAL_CONTROL=n
CONFIG_FIGURE_OF_EIGHT=n
CONFIG_MODULES_FW_RATE_CONTROL=n
CONFIG_MODE_NAVIGATOR_VTOL_TAKEOFF=n
CONFIG_MODULES_ROVER_ACKERMANN=n
CONFIG_MODULES_ROVER_DIFFERENTIAL=n
CONFIG_MODULES_ROVER_MECANUM=n
CONFIG_MODULES_UUV_ATT_CONTROL=n
CONFIG_MODULES_UUV_POS_CONTROL=n
CONFIG_MODULES_VTOL_ATT_CONTROL=n
CONFIG_MODULES_SPACECRAFT=n
CONFIG_MODULES_LOCAL_POSITION_ESTIMATOR=n
CONFIG_MODULES_ATTITUDE_ESTIMATOR_Q=n
CONFIG_MODULES_REPLAY=n
CONFIG_DRIVERS_GNSS_SEPTENTRIO=n
CONFIG_DRIVERS_OSD_MSP_OSD=n
CONFIG_EXAMPLES_DYN_HELLO=n
CONFIG_EXAMPLES_FAKE_GPS=n
CONFIG_EXAMPLES_FAKE_IMU=n
CONFIG_EXAMPLES_FAKE_MAGNETOMETER=n
CONFIG_EXAMPLES_HELLO=n
CONFIG_EXAMPLES_PX4_MAVLINK_DEBUG=n
CONFIG_EXAMPLES_PX4_SIMPLE_APP=n
CONFIG_EXAMPLES_WORK_ITEM=n
BOARD

rcs=$TREE/ROMFS/px4fmu_common/init.d-posix/rcS
sed -i 's/^replay trystart$/replay trystart || true/' "$rcs"
[[ $(tail -n 1 "$rcs") == "replay trystart || true" ]] || die "unexpected last line of $rcs"

if [[ ! -x $VENV/bin/python ]]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q ninja 'empy>=3.3,<4' jinja2 pyyaml kconfiglib pyros-genmsg \
    jsonschema future packaging toml lxml numpy psutil setuptools
fi
export PATH=$VENV/bin:$PATH GIT_SUBMODULES_ARE_EVIL=1
cmake -S "$TREE" -B "$BUILD" -G Ninja -DCONFIG=px4_sitl_sih -DCMAKE_BUILD_TYPE=RelWithDebInfo
nice -n "$NICE" ninja -C "$BUILD" -j "$JOBS"
echo "build.sh: built $BUILD/bin/px4 from PX4 $head"
