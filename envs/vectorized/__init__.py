"""The native vector env (:mod:`.vector`) and its infos in Gymnasium's vector layout
(:mod:`.vector_infos`)."""
