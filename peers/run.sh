#!/usr/bin/env bash
# chrono against its Python peers, side by side in one run (docs/experiments/python-api-throughput.md):
#  (a) env step throughput: chrono's criterion benches (Rust, single world and batched);
#  (b) the Python APIs: chrono_marl.parallel_env vs mpe2 simple_spread_v3's parallel API, and
#      chrono_marl.vector_env vs VMAS simple_spread on CPU, at 1,024 and 4,096 worlds;
#  (c) one MADDPG update: PyTorch on CPU (peers/bench_maddpg_torch.py) vs `cargo bench -p chrono-maddpg`;
#  (d) MAPPO training end to end at 1,024 worlds: PyTorch on VMAS simple_spread (peers/mappo_torch.py)
#      vs `cargo bench -p chrono-mappo` (docs/experiments/how-fast-does-mappo-train.md).
# Installs peers/requirements.txt and the package (crates/python) into .peers/venv (gitignored;
# torch's PyPI wheel brings ~5 GB of CUDA libraries). Everything runs under nice, one thread each.
# Output: stdout and .peers/results-<UTC time>.txt. Usage: peers/run.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.peers/venv
quick=0
[ "${1:-}" = "--quick" ] && quick=1
if [ ! -x "$venv/bin/pip" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check -r peers/requirements.txt
# maturin's build hook runs the `maturin` executable from PATH: the venv's.
PATH="$PWD/$venv/bin:$PATH" "$venv/bin/pip" install -q --disable-pip-version-check \
    --no-build-isolation --no-deps --force-reinstall ./crates/python
out=".peers/results-$(date -u +%Y%m%dT%H%M%SZ).txt"
if [ $quick = 1 ]; then
    envs_args=(--repeats 1 --seconds 1); crit=(--warm-up-time 1 --measurement-time 2); upd=(--updates 50 --repeats 1)
    ppo=(--iterations 3)
else
    envs_args=(--repeats 3 --seconds 3); crit=(--warm-up-time 2 --measurement-time 5); upd=(--updates 200 --repeats 3)
    ppo=(--iterations 8)
fi
{
    echo "# $(date -u +%FT%TZ) $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "## (a) chrono env step, Rust (criterion)"
    RAYON_NUM_THREADS=1 nice -n 5 cargo bench -q -p chrono-env --bench env_step -- "${crit[@]}" 2>/dev/null \
        | grep -E "^env_|thrpt"
    echo "## (b) Python APIs"
    nice -n 5 "$venv/bin/python" peers/bench_envs.py "${envs_args[@]}"
    echo "## (c) one MADDPG update"
    nice -n 5 "$venv/bin/python" peers/bench_maddpg_torch.py "${upd[@]}"
    nice -n 5 cargo bench -q -p chrono-maddpg --bench maddpg_update -- "n3_obs17/(256|1024)$" "${crit[@]}" 2>/dev/null \
        | grep -E "^maddpg_|time:"
    echo "## (d) MAPPO training, env steps/s with updates"
    nice -n 5 "$venv/bin/python" peers/mappo_torch.py --worlds 1024 "${ppo[@]}"
    nice -n 5 cargo bench -q -p chrono-mappo --bench mappo_iteration -- "n3_task4/1024$" "${crit[@]}" 2>/dev/null \
        | grep -E "^mappo_|time:|thrpt"
    echo "# done $(date -u +%FT%TZ), load: $(cut -d' ' -f1-3 /proc/loadavg)"
} | tee "$out"
echo "results in $out"
# (e) MAPPO beside JaxMARL's IPPO-FF (peers/jaxmarl/), one thread each, 200 iterations of 256
#     worlds (1.28 M env steps); its own venv, .peers/jax-venv. docs/performance.md has the table.
jvenv=.peers/jax-venv
[ -x "$jvenv/bin/pip" ] || python3 -m venv "$jvenv"
"$jvenv/bin/pip" install -q --disable-pip-version-check -r peers/jaxmarl/requirements.txt
its=200; [ $quick = 1 ] && its=20
{
    echo "## (e) MAPPO vs JaxMARL IPPO-FF, $its iterations x 256 worlds, load: $(cut -d' ' -f1-3 /proc/loadavg)"
    cargo build -q --release -p chrono-cli
    /usr/bin/time -f "chrono CPU s: %U user + %S sys, %e wall s" taskset -c 0 nice -n 5 target/release/chrono train \
        --config configs/mappo.toml --set mappo-train.iterations=$its --set mappo-train.eval-every=$its \
        --out "$(mktemp -d)/mappo" 2>&1 | tail -2
    taskset -c 0 nice -n 5 "$jvenv/bin/python" peers/jaxmarl/ippo_ff.py --worlds 256 --iterations $its 2>&1 | grep -E "^RESULT"
} | tee -a "$out"
echo "(e) appended to $out"
