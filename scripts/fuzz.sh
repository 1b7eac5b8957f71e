#!/usr/bin/env bash
# Fuzzes the scene parser with libFuzzer (clang-14, Debian's libfuzzer-14-dev) for a bounded
# time: builds fuzz/fuzz_scene.cpp with ASan + UBSan in its own build directory (the normal
# build is unaffected), seeds the corpus with scenes/*.toml and runs.
#   scripts/fuzz.sh            # 60 s
#   SECONDS_LIMIT=600 scripts/fuzz.sh
# A crash, a sanitizer report, an exception other than SceneError or a canonical TOML that
# does not parse back to itself stops it with the input saved as build-fuzz/crash-*.
set -euo pipefail
cd "$(dirname "$0")/.."
limit=${SECONDS_LIMIT:-60}
dir=${BUILD_DIR:-build-fuzz}
if ! dpkg-query -W -f='${Status}' libfuzzer-14-dev 2>/dev/null | grep -q "install ok installed"; then
  scripts/install-deps.sh --fuzz
fi
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSHAKER_FUZZ=ON \
      -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14
cmake --build "$dir" --target fuzz_scene
corpus="$dir/corpus"
mkdir -p "$corpus"
cp scenes/*.toml fuzz/regressions/*.toml "$corpus/"
# The dictionary: every scene key, so that mutations reach deep fields quickly.
build_dict() {
  sed -n 's/^ *{"\([a-z_]*\)\.\([a-z_]*\)".*/"\1"\n"\2"/p' core/scene/scene_schema.cpp | sort -u
  printf '"["\n"]"\n"="\n"true"\n"false"\n"\\"slit\\""\n"\\"bulk\\""\n"\\"fronts\\""\n"\\"soft\\""\n'
}
build_dict > "$dir/scene.dict"
cd "$dir"
exec ./fuzz/fuzz_scene -max_total_time="$limit" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
     -dict=scene.dict -print_final_stats=1 corpus
