"""Files in and out: atomic writes (:mod:`.atomic`) and the export formats (:mod:`.export`:
NPZ, CSV, JSON manifest, CCSDS OEM/AEM).
"""
