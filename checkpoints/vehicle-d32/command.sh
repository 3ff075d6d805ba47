set -u
cd /work/main; . .venv/bin/activate
M='model={"d_embed":32,"n_heads":2,"d_ff":64,"n_layers":2}'
for pol in transmpc bigru mlp ttt mamba; do
  extra=""; [ $pol = mlp ] && extra="--horizons 5 10 15 20"
  /usr/bin/time -f "$pol %e s" python -m train --preset default --policy $pol --steps 1500 --set "$M" --set chunk=100 --set checkpoint_every=500 --no-summary $extra --out checkpoints/vehicle-d32/$pol 2>&1 | tr '\r' '\n' | grep -v "^training" > checkpoints/vehicle-d32/$pol.txt
done
