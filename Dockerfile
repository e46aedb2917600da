# fibrousx on Debian 13 with the same package list as stack/run.
#   docker build -t fibrousx .
#   docker run --rm -v "$PWD/output:/src/fibrousx/output" fibrousx            # main job
#   docker run --rm fibrousx stack/run test                                   # test suite
FROM debian:trixie-slim
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
COPY stack/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(sed -e 's/#.*//' /tmp/packages.txt) \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src/fibrousx
COPY . .
# create .venv (system packages + fibrousx editable) once, at build time
RUN stack/run true
CMD ["stack/run", "main"]
