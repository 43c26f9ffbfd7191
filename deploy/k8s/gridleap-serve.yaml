# gridleap serve on a cluster, rendering data where it lies in S3 (or MinIO, Ceph): a ConfigMap
# with the catalog (dataset ids -> sources; clients only ever see the ids), a Deployment whose
# S3 credentials and API token come from a Secret, and a Service in front of it.
#
#   kubectl create secret generic gridleap-s3 \
#     --from-literal=AWS_ACCESS_KEY_ID=... --from-literal=AWS_SECRET_ACCESS_KEY=... \
#     --from-literal=GRIDLEAP_TOKEN=$(openssl rand -hex 16)
#   kubectl apply -f deploy/k8s/gridleap-serve.yaml
#
# Edit the catalog below (or: kubectl create configmap gridleap-catalog --from-file=catalog.json).
# AWS_ENDPOINT_URL points at an S3-compatible store; drop it for AWS itself.
apiVersion: v1
kind: ConfigMap
metadata:
  name: gridleap-catalog
data:
  catalog.json: |
    {
      "datasets": {
        "mni152": {"source": "s3://imaging/mni152_t1.glstore", "title": "MNI152 T1"},
        "cells": {"source": "s3://imaging/cells.ome.zarr", "channel": 1, "time": 0,
                  "tf": {"colors": [[0, 0, 0, 0], [1, 0.2, 1, 0.4]], "opacity": [[0, 0], [0.2, 0], [1, 0.8]]}}
      }
    }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gridleap-serve
  labels: {app: gridleap-serve}
spec:
  replicas: 1
  selector:
    matchLabels: {app: gridleap-serve}
  template:
    metadata:
      labels: {app: gridleap-serve}
    spec:
      containers:
        - name: gridleap
          image: gridleap:latest
          args: ["serve", "--listen", "0.0.0.0:8080", "--catalog", "/etc/gridleap/catalog.json",
                 "--procedural", "none", "--cache-mb", "2048", "--pool-mb", "2048"]
          ports:
            - {name: http, containerPort: 8080}
          env:
            - name: AWS_ACCESS_KEY_ID
              valueFrom: {secretKeyRef: {name: gridleap-s3, key: AWS_ACCESS_KEY_ID}}
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom: {secretKeyRef: {name: gridleap-s3, key: AWS_SECRET_ACCESS_KEY}}
            - name: GRIDLEAP_TOKEN   # required off loopback
              valueFrom: {secretKeyRef: {name: gridleap-s3, key: GRIDLEAP_TOKEN}}
            - {name: AWS_REGION, value: us-east-1}
            - {name: AWS_ENDPOINT_URL, value: "http://minio.storage.svc:9000"}
            # Fetched chunks kept on the pod's own disk (bounded; never the data's bucket).
            - {name: GRIDLEAP_CHUNK_CACHE, value: /cache/chunks}
            - {name: GRIDLEAP_CHUNK_CACHE_MB, value: "8192"}
            - {name: XDG_CACHE_HOME, value: /cache}   # the Vulkan pipeline cache
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /livez, port: http}
            initialDelaySeconds: 10
            periodSeconds: 10
          resources:
            requests: {cpu: "4", memory: 8Gi}
            limits:
              memory: 12Gi
              # nvidia.com/gpu: 1   # a GPU node (with the NVIDIA device plugin); without it, lavapipe on the CPUs
          securityContext:
            runAsNonRoot: true
            runAsUser: 10001
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - {name: catalog, mountPath: /etc/gridleap, readOnly: true}
            - {name: cache, mountPath: /cache}
      volumes:
        - name: catalog
          configMap: {name: gridleap-catalog}
        - name: cache
          emptyDir: {sizeLimit: 10Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: gridleap-serve
spec:
  selector: {app: gridleap-serve}
  ports:
    - {name: http, port: 80, targetPort: http}
