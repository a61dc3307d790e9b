Import:
- configs/pose/metafile.yml
- configs/action/metafile.yml
