#!/usr/bin/env bash
# Builds the Debian package (tools/package-deb.sh) and inspects it, as CI does:
# - `dpkg-deb -c`: every file the package must install, at its path, with its mode and owned by root; the
#   program stripped, its debug information in the kaspar-teach-dbgsym package beside it;
# - `dpkg-deb -f`: the Depends name the linked libraries and the ones the window and media open at run time;
# - the desktop entry passes desktop-file-validate; the udev rules parse (`udevadm verify` where systemd has
#   it, and tools/check_udev_rules.py in any case);
# - every manual page renders with `man -l`, without a warning; the bash and fish completions load and
#   complete a subcommand's flag, zsh's parses;
# - unpacked into a folder, the program runs as an installed program: `--version` says the version and the
#   commit, `headless --fast` records into the user's data folder ($XDG_DATA_HOME/kaspar-teach/sessions),
#   and `report` reads that recording.
#   bash tools/check-deb.sh [PACKAGE.deb]     (builds one when none is given)
set -euo pipefail
cd "$(dirname "$0")/.."

deb=${1:-}
if [ -z "$deb" ]; then
  bash tools/package-deb.sh
  deb=$(ls -t target/debian/kaspar-teach_*_amd64.deb | head -1)
fi
[ -f "$deb" ] || { echo "no package at $deb" >&2; exit 1; }
echo "== checking $deb" >&2
fail() { echo "FAIL: $*" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# the listing: "mode owner/group size date time ./path", root's numeric ids written as root
dpkg-deb -c "$deb" | awk '{ sub(/^0\/0$/, "root/root", $2); print $1, $2, $6 }' > "$work/listing"
expect() { # mode path
  grep -qxF -- "$1 root/root ./$2" "$work/listing" || fail "$2 is not in the package as $1 root/root"
}
expect -rwxr-xr-x usr/bin/kaspar-teach
for f in usr/share/kaspar-teach/config.ron usr/share/kaspar-teach/robots/kaspar-1c.ron \
  usr/share/kaspar-teach/robots/kaspar-3.ron usr/share/kaspar-teach/sounds/no_idea.ogg \
  usr/share/applications/kaspar-teach.desktop usr/share/icons/hicolor/scalable/apps/kaspar-teach.svg \
  usr/lib/udev/rules.d/70-kaspar-teach-button-box.rules usr/lib/udev/rules.d/70-kaspar-teach-servo-adapters.rules \
  usr/share/man/man1/kaspar-teach.1.gz usr/share/man/man1/kaspar-teach-headless.1.gz \
  usr/share/man/man1/kaspar-teach-study-init.1.gz \
  usr/share/bash-completion/completions/kaspar-teach usr/share/zsh/vendor-completions/_kaspar-teach \
  usr/share/fish/vendor_completions.d/kaspar-teach.fish \
  usr/share/doc/kaspar-teach/README.md usr/share/doc/kaspar-teach/LICENSE-MIT \
  usr/share/doc/kaspar-teach/LICENSE-APACHE usr/share/doc/kaspar-teach/copyright \
  usr/share/doc/kaspar-teach/guide/index.html usr/share/doc/kaspar-teach/guide/safety.html; do
  expect -rw-r--r-- "$f"
done
for size in 16 32 48 64 128 256; do
  expect -rw-r--r-- "usr/share/icons/hicolor/${size}x${size}/apps/kaspar-teach.png"
done
[ "$(grep -c '\.ogg$' "$work/listing")" -eq "$(ls assets/sounds/*.ogg | wc -l)" ] || fail "not every voice clip is packaged"
# a manual page for every command the program has (its subcommands' own pages included)
for sub in gui headless simulate sim-robot save-poses stats phrases report review export media media-align \
  study study-init study-status study-exclude study-export sweep power; do
  expect -rw-r--r-- "usr/share/man/man1/kaspar-teach-$sub.1.gz"
done
# nothing writable by others, nothing set-uid, nothing owned by anyone else
awk '$1 !~ /^d/ && ($1 ~ /w.$/ || $1 ~ /s/ || $2 != "root/root") { print }' "$work/listing" > "$work/odd"
[ ! -s "$work/odd" ] || { cat "$work/odd" >&2; fail "files with odd modes or owners"; }

depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends" >&2
for d in libasound2 libgstreamer1.0-0 libxcursor1 libxi6 libxkbcommon-x11-0 libxrandr2 libvulkan1 \
  libegl1 libgl1-mesa-dri gstreamer1.0-plugins-base gstreamer1.0-plugins-good; do
  grep -qE "(^|, )$d( |,|$)" <<< "$depends" || fail "Depends lacks $d"
done

root=$work/root
dpkg-deb -x "$deb" "$root"
# the program stripped, its line tables in the -dbgsym package beside it
if readelf -S "$root/usr/bin/kaspar-teach" | grep -qE '\.debug_(info|line|str)'; then fail "/usr/bin/kaspar-teach is not stripped"; fi
dbgsym=$(dirname "$deb")/$(basename "$deb" | sed 's/^kaspar-teach_/kaspar-teach-dbgsym_/; s/\.deb$/.ddeb/')
[ -f "$dbgsym" ] || fail "no debug symbols package beside the package ($dbgsym)"
dpkg-deb -c "$dbgsym" | grep -q '\./usr/lib/debug/\.build-id/.*\.debug$' || fail "$dbgsym holds no .build-id debug file"
desktop-file-validate "$root/usr/share/applications/kaspar-teach.desktop" || fail "the desktop entry is not valid"
if udevadm verify --help >/dev/null 2>&1; then
  udevadm verify "$root"/usr/lib/udev/rules.d/*.rules || fail "udevadm verify refuses the rules"
fi
python3 tools/check_udev_rules.py "$root"/usr/lib/udev/rules.d/*.rules || fail "the udev rules do not parse"

for page in "$root"/usr/share/man/man1/*.1.gz; do
  out=$(MANWIDTH=80 MANROFFOPT=-ww man -l "$page" 2>"$work/man-err") || fail "man -l $page failed"
  [ ! -s "$work/man-err" ] || { cat "$work/man-err" >&2; fail "man -l $page warned"; }
  name=$(basename "$page" .1.gz)
  grep -q "^NAME" <<< "$out" && grep -q "$name" <<< "$out" || fail "$page does not render its NAME"
done

# the bash completion loads, and completes a command and a flag
bash --norc --noprofile -c '
  source "$1" || exit 1
  complete -p kaspar-teach >/dev/null || exit 2
  fn=$(complete -p kaspar-teach | sed -n "s/.*-F \([^ ]*\).*/\1/p")
  COMP_WORDS=(kaspar-teach hea); COMP_CWORD=1; COMP_LINE="kaspar-teach hea"; COMP_POINT=${#COMP_LINE}
  "$fn" kaspar-teach hea kaspar-teach
  [[ " ${COMPREPLY[*]} " == *" headless "* ]] || { echo "no headless in: ${COMPREPLY[*]}"; exit 3; }
  COMP_WORDS=(kaspar-teach headless --fa); COMP_CWORD=2; COMP_LINE="kaspar-teach headless --fa"
  COMP_POINT=${#COMP_LINE}
  "$fn" kaspar-teach --fa headless
  [[ " ${COMPREPLY[*]} " == *" --fast "* ]] || { echo "no --fast in: ${COMPREPLY[*]}"; exit 4; }
' _ "$root/usr/share/bash-completion/completions/kaspar-teach" || fail "the bash completion does not load or complete"
# zsh's parses; fish's parses and completes a subcommand's flag
zsh -n "$root/usr/share/zsh/vendor-completions/_kaspar-teach" || fail "the zsh completion does not parse"
fish_completion=$root/usr/share/fish/vendor_completions.d/kaspar-teach.fish
fish -n "$fish_completion" || fail "the fish completion does not parse"
fish --no-config -c "source '$fish_completion'; complete -C 'kaspar-teach headless --fa'" | grep -q '^--fast' ||
  fail "the fish completion does not complete headless --fa"

# run as installed: the unpacked /usr/bin is not a source tree
home=$work/home
mkdir -p "$home"
run() { (cd "$home" && env -i HOME="$home" PATH=/usr/bin:/bin LANG=C.UTF-8 "$root/usr/bin/kaspar-teach" "$@"); }
version=$(run --version)
grep -qE "^kaspar-teach [0-9]+\.[0-9]+\.[0-9]+ \(commit [0-9a-f]{7,}" <<< "$version" || fail "--version said: $version"
recording=$(run headless --fast --seed 5)
case "$recording" in
  "$home/.local/share/kaspar-teach/sessions/"*.ron) ;;
  *) fail "headless recorded into $recording, not the user's data folder" ;;
esac
[ -s "$recording" ] || fail "no recording at $recording"
[ ! -e "$home/sessions" ] || fail "an installed program made sessions/ in the current folder"
# a shipped body by its name, from the installed /usr/share/kaspar-teach/robots/
run headless --fast --seed 6 --body kaspar-3 > /dev/null || fail "headless --body kaspar-3 did not find the shipped body"
run report "$home/.local/share/kaspar-teach/sessions" -o "$work/report" > "$work/report.log" ||
  { cat "$work/report.log" >&2; fail "report failed"; }
[ -s "$work/report/summary.json" ] || fail "the report wrote no summary.json"
echo "OK: $deb ($(du -h "$deb" | cut -f1)), $(wc -l < "$work/listing") entries; $version" >&2
