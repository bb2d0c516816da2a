#!/bin/bash
echo "start $(date -u +%T) load $(cat /proc/loadavg)"
for r in 1 2 3 4 5 6; do
  for v in pfbench-old pfbench; do
    echo "$v t0 $(/tmp/acu/pf/$v 40 0)"
    echo "$v t1 $(/tmp/acu/pf/$v 40 1)"
  done
done
echo "end $(date -u +%T) load $(cat /proc/loadavg)"
