#!/usr/bin/env bash
# Installs the system packages shadecheck's tests and renderer need, if they are missing:
#   mesa-vulkan-drivers  lavapipe, a software Vulkan driver (rendering on machines without a GPU)
#   glslang-tools        glslangValidator, the Khronos reference compiler (a test oracle)
#   spirv-tools          spirv-val (a test oracle for the SPIR-V we emit)
#   chromium             headless Chromium (the tests that load `grade --report`'s HTML and
#                        drive the `preview` page)
#   chromium-driver      ChromeDriver, WebDriver for Chromium (real key presses and clicks on
#                        the `preview` page)
# On a machine with a GPU driver and these tools, it does nothing.
set -euo pipefail
missing=()
command -v glslangValidator >/dev/null 2>&1 || missing+=(glslang-tools)
command -v spirv-val >/dev/null 2>&1 || missing+=(spirv-tools)
command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 \
  || missing+=(chromium)
command -v chromedriver >/dev/null 2>&1 || missing+=(chromium-driver)
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 && ! ls /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then
  missing+=(mesa-vulkan-drivers)
fi
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "setup: installing ${missing[*]} (Debian packages)" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >&2
