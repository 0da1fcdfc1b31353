"""The benchmark harness of amsip_pin: the timing suite of `amsip-pin bench` (`suite`, its
families in `evaluation`, `control`, `safety`, `sweeps`, `viewer`), the paired runs against
a baseline revision (`baseline`, `paired`, `paired_child`) and the sweep specs
(`studies/*.toml`). It lives in a clone, not in the wheel, and imports only amsip_pin's
public modules; the package never imports it."""
