#!/bin/sh
# c_api_csharp: compiles CApiTest.cs with mcs and runs it under mono against libenvmotion_c
# (found through a dllmap config next to the .exe, and LD_LIBRARY_PATH as a fallback).
# Exit 77 (ctest SKIP) when Mono is missing, except under CI=true, where that fails.
# usage: run_csharp.sh SOURCE.cs OUTDIR LIBRARY_FILE MODEL.emw REFERENCE.txt
# SPDX-License-Identifier: MIT
set -u
src=$1
out=$2
lib=$3
model=$4
ref=$5
mcs_bin=$(command -v mcs || true)
mono_bin=$(command -v mono || true)
if [ -z "$mcs_bin" ] || [ -z "$mono_bin" ]; then
  if [ "${CI:-}" = "true" ]; then
    echo "c_api_csharp: mcs or mono not found and CI=true: failing (Debian: apt-get install mono-mcs mono-runtime)"
    exit 1
  fi
  echo "c_api_csharp: SKIP: mcs or mono not found (Debian: apt-get install mono-mcs mono-runtime)"
  exit 77
fi
mkdir -p "$out" || exit 1
"$mcs_bin" -nologo -warnaserror -out:"$out/CApiTest.exe" "$src" || exit 1
cat > "$out/CApiTest.exe.config" <<CONFIG
<configuration>
  <dllmap dll="envmotion_c" target="$lib"/>
</configuration>
CONFIG
libdir=$(dirname "$lib")
LD_LIBRARY_PATH="$libdir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" exec "$mono_bin" --debug "$out/CApiTest.exe" "$model" "$ref"
