#!/usr/bin/env bash
# Builds the Fast DDS peer (needs Debian's libfastrtps-dev, fastddsgen with a Java runtime,
# g++) into target/fastdds-peer/armcmm_fastdds_peer.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=target/fastdds-peer
mkdir -p "$out/gen"
fastddsgen -cs -replace -d "$out/gen" tests/fastdds/ros_types.idl >/dev/null
g++ -std=c++17 -O2 -o "$out/armcmm_fastdds_peer" -I "$out/gen" \
  tests/fastdds/peer.cpp "$out/gen/ros_types.cxx" "$out/gen/ros_typesPubSubTypes.cxx" \
  -lfastrtps -lfastcdr
echo "built $out/armcmm_fastdds_peer"
